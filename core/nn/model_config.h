// The shape transformer's hyper-parameters and input normalisation, free of
// LibTorch so trainers, tools and the model file can use it.
//
// Inputs are normalised before they reach the network: displacements and
// offsets (T* - T0, S0 - T0, the predicted target displacement) are divided by
// displacement_scale_mm (10 mm: a typical expression moves a vertex 0-20 mm),
// positions are centred on the template's bounding-box centre and divided by
// position_scale_mm (100 mm: a face is about 2 units across).
#ifndef NFDT_CORE_NN_MODEL_CONFIG_H_
#define NFDT_CORE_NN_MODEL_CONFIG_H_

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace nfdt::nn {

struct ModelConfig {
  // Paper defaults (Chandran et al. 2025, Sec. 3.2): 4 blocks of width 256,
  // full self-attention.
  int width = 256;    // token width D
  int blocks = 4;     // transformer blocks B
  int heads = 8;      // attention heads (width % heads == 0)
  int mlp_ratio = 4;  // hidden width of each block's MLP = ratio * D
  std::string attention = "full";  // "full" or "induced"
  int inducing = 64;               // m inducing tokens of the induced attention
  int query_chunk = 1024;  // queries per chunk of the written-out attention

  // When true the network predicts a correction added to the template
  // displacement at the vertex (delta transfer), and the output layer starts
  // at zero, so an untrained model equals delta transfer. The paper predicts
  // the displacement directly (false).
  bool delta_skip = false;
  // With delta_skip: the correction at a vertex is scaled by
  // 1 - exp(-|T* - T0| / correction_gate_mm), so where the template does not
  // move the target does not either (an expression is local; without the
  // gate a trained network adds a little noise on every still vertex).
  // 0 = no gate.
  double correction_gate_mm = 0.0;
  // With delta_skip: the output MLP also gives a 3 by 3 matrix M per vertex
  // and the prediction is d + M d + (gated) correction, d = T* - T0. A
  // person's motion is mostly a per-vertex linear map of the template's (a
  // longer lever arm to the jaw hinge, a turned smile: measured on the
  // synthetic world, one fixed map per vertex fitted on one performance
  // reproduces another at 0.2-0.7 of delta transfer's error), and a product
  // of two inputs is what a plain MLP learns slowly. M starts at zero, so an
  // untrained model is still delta transfer. false in older files.
  bool linear_map = false;
  // A global identity code: the mean over the target's vertices of its
  // neutral offset (S0 - T0) times [1, position, position bands], an MLP of it
  // scaling and shifting every target token (FiLM). How a person moves at one
  // vertex depends on the whole face (where the jaw hinge sits, how wide the
  // face is); on the synthetic world a ridge regression of the per-vertex map
  // on this code alone predicts held-out people's sequences at 0.54 of delta
  // transfer's error. Starts as the identity (no effect). false in older
  // files.
  bool identity_code = false;
  // With linear_map and identity_code: the map also gets a part linear in
  // the identity code, M += sum_k z_k G_k, z = a learned projection of the
  // pooled code to identity_rank numbers, G_k per-vertex 3x3 maps from the
  // output MLP. A ridge regression of the per-vertex map on the pooled code
  // (linear in it, a map per vertex) generalises to new people far better
  // than the network does (models/README.md); this gives the network that
  // form directly. The G_k start at zero. 0 = off (older files).
  int identity_rank = 0;
  // A learned code per template vertex (D numbers, starting at zero) added
  // to the target tokens: the value is the template's vertex count, 0 = off
  // (older files). A Fourier encoding of the position draws smooth fields a
  // few mm wide at best; a person's way of moving changes across a lip
  // line or an eyelid within a vertex or two, and a per-vertex table (one
  // row per template vertex, as the ridge regression's per-vertex maps have)
  // can hold that. A target of another topology reads the table at its
  // correspondence (barycentric weights of a template triangle).
  int vertex_codes = 0;
  // With delta_skip: the rank K of the model's identity prior (core/nn/
  // identity_prior.h), a per-vertex map linear in the template displacement
  // and in K principal-component coordinates of the target's neutral,
  // fitted in closed form by the trainer; the network's correction is added
  // to its prediction instead of to delta transfer (an untrained network is
  // the prior). The model file holds the prior. 0 = off (older files).
  int identity_prior = 0;
  // With identity_prior: the template MLP also reads the prior's normalised
  // displacement at each token (3 channels), so the network sees what it
  // corrects instead of only adding to it. false = off (older files).
  bool prior_input = false;
  // Positions enter the encoders with sin/cos(2^k pi p) for k < bands of the
  // normalised position p (a Fourier encoding: an MLP over raw coordinates
  // only draws smooth fields; the corrections are local, a few mm wide).
  // 0 = raw positions only (older files).
  int position_bands = 0;

  double displacement_scale_mm = 10.0;
  double position_scale_mm = 100.0;
  double center_mm[3] = {0, 0, 0};  // template bounding-box centre

  // Names the first bad field.
  absl::Status Validate() const;
  // "full" or "induced(64)".
  std::string AttentionLabel() const;

  // One "key=value" line per field (linear_map, identity_code,
  // identity_rank, vertex_codes, identity_prior and prior_input only when
  // on); Parse accepts
  // exactly that text (unknown keys are an error naming the key).
  std::string Serialize() const;
  static absl::StatusOr<ModelConfig> Parse(const std::string& text);
};

// Floating-point operations (2 per multiply-add) of one forward pass over a
// frame of `vertices` tokens, attention included (benchmarks, ETA).
double ForwardFlops(const ModelConfig& config, int64_t vertices);

// Measured fp32 matrix-multiply rate of this machine through LibTorch,
// GFLOP/s, for square matrices of size n (the benchmarks' reference).
double MeasureMatmulGflops(int n, int repeats);

}  // namespace nfdt::nn

#endif  // NFDT_CORE_NN_MODEL_CONFIG_H_
