// The shape transformer (Chandran et al. 2025, Fig. 3) in LibTorch. Included
// only by core/nn sources: everything outside uses the LibTorch-free headers
// (model_config.h, learner.h, engine.h).
//
// Tokens: template MLP over [(T* - T0), T0] plus target MLP over [(S0 - T0),
// S0] (features.h), summed into D-dim tokens; B pre-norm blocks (attention,
// MLP); a pointwise output MLP predicting the normalised target displacement.
#ifndef NFDT_CORE_NN_SHAPE_TRANSFORMER_H_
#define NFDT_CORE_NN_SHAPE_TRANSFORMER_H_

#include <torch/torch.h>

#include <string>

#include "core/nn/model_config.h"

namespace nfdt::nn {

struct AttentionOptions {
  AttentionOptions(int64_t width, int64_t heads)
      : width_(width), heads_(heads) {}
  TORCH_ARG(int64_t, width);
  TORCH_ARG(int64_t, heads);
  TORCH_ARG(int64_t, query_chunk) = 1024;
};

// Multi-head attention of queries [B, Nq, D] over a context [B, Nk, D]. On
// LibTorch < 2 it is written out with matmul and softmax over chunks of
// query_chunk queries, so memory is O(query_chunk * Nk) per head.
class CrossAttentionImpl : public torch::nn::Module {
 public:
  explicit CrossAttentionImpl(const AttentionOptions& options);
  torch::Tensor forward(const torch::Tensor& queries,
                        const torch::Tensor& context);

  AttentionOptions options;
  torch::nn::Linear q{nullptr}, k{nullptr}, v{nullptr}, out{nullptr};
};
TORCH_MODULE(CrossAttention);

struct BlockOptions {
  BlockOptions(int64_t width, int64_t heads) : width_(width), heads_(heads) {}
  TORCH_ARG(int64_t, width);
  TORCH_ARG(int64_t, heads);
  TORCH_ARG(int64_t, mlp_ratio) = 4;
  TORCH_ARG(std::string, attention) = "full";  // "full" or "induced"
  TORCH_ARG(int64_t, inducing) = 64;
  TORCH_ARG(int64_t, query_chunk) = 1024;
};

// Pre-norm transformer block: x + Attn(LN(x)), then x + MLP(LN(x)). The
// induced variant (Set Transformer's ISAB) attends m learned inducing tokens
// to the tokens, then the tokens to those m summaries: O(N m) instead of N^2.
class BlockImpl : public torch::nn::Module {
 public:
  explicit BlockImpl(const BlockOptions& options);
  torch::Tensor forward(torch::Tensor x);

  BlockOptions options;
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  CrossAttention attention{nullptr};
  CrossAttention induce{nullptr};  // induced only: inducing tokens <- tokens
  torch::Tensor inducing_tokens;   // induced only: [m, D]
  torch::nn::Linear fc1{nullptr}, fc2{nullptr};
};
TORCH_MODULE(Block);

class ShapeTransformerImpl : public torch::nn::Module {
 public:
  explicit ShapeTransformerImpl(const ModelConfig& config);

  // target_features: [B or 1, N, 6] -> target code [B or 1, N, D] (D +
  // identity_rank with it: the projected identity code, the same on every
  // token). Depends only on the target neutral, so the engine caches it per
  // target. vertex_code: [B or 1, N, D], the vertex table read at the
  // tokens (VertexCodes); needed with config.vertex_codes, ignored without.
  torch::Tensor EncodeTarget(const torch::Tensor& target_features,
                             const torch::Tensor& vertex_code = {});
  // The vertex table read at template vertices: corners [..., K] (int64
  // template vertex indices) weighted by weights [..., K] (a triangle's
  // barycentric coordinates, or K = 1 and weight 1 for a template vertex
  // itself) -> [..., D].
  torch::Tensor VertexCodes(const torch::Tensor& corners,
                            const torch::Tensor& weights);
  // template_features: [B, N, 6]; target_code: [B or 1, N, D]. Returns the
  // normalised target displacement [B, N, 3]. prior: [B, N, 3], the identity
  // prior's normalised displacement (identity_prior.h), which the
  // correction is added to instead of delta transfer; needed with
  // config.identity_prior, ignored without.
  torch::Tensor Decode(const torch::Tensor& template_features,
                       const torch::Tensor& target_code,
                       const torch::Tensor& prior = {});
  torch::Tensor forward(const torch::Tensor& template_features,
                        const torch::Tensor& target_features,
                        const torch::Tensor& vertex_code = {},
                        const torch::Tensor& prior = {}) {
    return Decode(template_features, EncodeTarget(target_features, vertex_code),
                  prior);
  }

  ModelConfig config;
  torch::nn::Sequential template_mlp{nullptr}, target_mlp{nullptr};
  torch::nn::Sequential identity_mlp{nullptr};     // identity_code only
  torch::nn::Linear identity_projection{nullptr};  // identity_rank only
  torch::Tensor vertex_table;  // vertex_codes only: [vertex_codes, D]
  torch::nn::ModuleList blocks{nullptr};
  torch::nn::LayerNorm out_norm{nullptr};
  torch::nn::Sequential output_mlp{nullptr};
};
TORCH_MODULE(ShapeTransformer);

}  // namespace nfdt::nn

#endif  // NFDT_CORE_NN_SHAPE_TRANSFORMER_H_
