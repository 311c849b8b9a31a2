#include "core/nn/shape_transformer.h"

#include <chrono>
#include <cmath>

#include "core/nn/features.h"

namespace nfdt::nn {
namespace {

namespace F = torch::nn::functional;

// [B, N, D] -> [B, H, N, D/H]
torch::Tensor SplitHeads(const torch::Tensor& x, int64_t heads) {
  const auto b = x.size(0), n = x.size(1), d = x.size(2);
  return x.view({b, n, heads, d / heads}).transpose(1, 2);
}

// Encoder inputs per vertex: the features plus 6 per position band.
int64_t EncoderInputs(const ModelConfig& c) {
  return kFeatureChannels + 6 * c.position_bands;
}

// [B, N, kFeatureChannels] -> [B, N, EncoderInputs]: appends
// sin/cos(2^k pi p), k < bands, of the position channels p (3..5).
torch::Tensor WithPositionBands(const torch::Tensor& features, int bands) {
  if (bands == 0) return features;
  torch::Tensor p = features.narrow(2, 3, 3);
  std::vector<torch::Tensor> parts{features};
  for (int k = 0; k < bands; ++k) {
    torch::Tensor a = p * (M_PI * std::ldexp(1.0, k));
    parts.push_back(torch::sin(a));
    parts.push_back(torch::cos(a));
  }
  return torch::cat(parts, 2);
}

// Output MLP channels: the displacement (or correction), plus the 3 by 3
// map M ahead of it with linear_map.
// With identity_rank, the identity_rank maps G_k after those.
int64_t OutputChannels(const ModelConfig& c) {
  return c.linear_map ? 12 + 9 * c.identity_rank : 3;
}

// Identity code size: 3 offset channels times [1, position, bands].
int64_t IdentityCodeSize(const ModelConfig& c) {
  return 3 * (EncoderInputs(c) - 2);
}

torch::nn::Sequential TokenMlp(int64_t inputs, int64_t width) {
  return torch::nn::Sequential(torch::nn::Linear(inputs, width),
                               torch::nn::GELU(),
                               torch::nn::Linear(width, width));
}

}  // namespace

CrossAttentionImpl::CrossAttentionImpl(const AttentionOptions& o) : options(o) {
  q = register_module("q", torch::nn::Linear(o.width(), o.width()));
  k = register_module("k", torch::nn::Linear(o.width(), o.width()));
  v = register_module("v", torch::nn::Linear(o.width(), o.width()));
  out = register_module("out", torch::nn::Linear(o.width(), o.width()));
}

torch::Tensor CrossAttentionImpl::forward(const torch::Tensor& queries,
                                          const torch::Tensor& context) {
  const int64_t heads = options.heads();
  torch::Tensor qh = SplitHeads(q(queries), heads);
  torch::Tensor kh = SplitHeads(k(context), heads);
  torch::Tensor vh = SplitHeads(v(context), heads);
  torch::Tensor attended;
#if TORCH_VERSION_MAJOR >= 2
  attended = at::scaled_dot_product_attention(qh, kh, vh);
#else
  const double scale = 1.0 / std::sqrt(static_cast<double>(qh.size(-1)));
  const int64_t nq = qh.size(2);
  const int64_t chunk = options.query_chunk();
  torch::Tensor kt = kh.transpose(-2, -1);
  if (nq <= chunk) {
    attended =
        torch::matmul(torch::softmax(torch::matmul(qh, kt) * scale, -1), vh);
  } else {
    std::vector<torch::Tensor> parts;
    for (int64_t s = 0; s < nq; s += chunk) {
      torch::Tensor qc = qh.narrow(2, s, std::min(chunk, nq - s));
      parts.push_back(
          torch::matmul(torch::softmax(torch::matmul(qc, kt) * scale, -1), vh));
    }
    attended = torch::cat(parts, 2);
  }
#endif
  const auto b = queries.size(0), n = queries.size(1);
  return out(attended.transpose(1, 2).reshape({b, n, options.width()}));
}

BlockImpl::BlockImpl(const BlockOptions& o) : options(o) {
  norm1 = register_module(
      "norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({o.width()})));
  norm2 = register_module(
      "norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({o.width()})));
  AttentionOptions ao(o.width(), o.heads());
  ao.query_chunk(o.query_chunk());
  attention = register_module("attention", CrossAttention(ao));
  if (o.attention() == "induced") {
    induce = register_module("induce", CrossAttention(ao));
    inducing_tokens = register_parameter(
        "inducing_tokens", torch::randn({o.inducing(), o.width()}) * 0.02);
  }
  fc1 = register_module(
      "fc1", torch::nn::Linear(o.width(), o.width() * o.mlp_ratio()));
  fc2 = register_module(
      "fc2", torch::nn::Linear(o.width() * o.mlp_ratio(), o.width()));
}

torch::Tensor BlockImpl::forward(torch::Tensor x) {
  torch::Tensor h = norm1(x);
  if (options.attention() == "induced") {
    torch::Tensor inducing =
        inducing_tokens.unsqueeze(0).expand({x.size(0), -1, -1});
    torch::Tensor summary = induce(inducing, h);  // [B, m, D]
    x = x + attention(h, summary);
  } else {
    x = x + attention(h, h);
  }
  return x + fc2(F::gelu(fc1(norm2(x))));
}

ShapeTransformerImpl::ShapeTransformerImpl(const ModelConfig& c) : config(c) {
  const int64_t d = c.width;
  template_mlp = register_module(
      "template_mlp", TokenMlp(EncoderInputs(c) + (c.prior_input ? 3 : 0), d));
  target_mlp = register_module("target_mlp", TokenMlp(EncoderInputs(c), d));
  if (c.identity_code) {
    identity_mlp = register_module(
        "identity_mlp",
        torch::nn::Sequential(torch::nn::Linear(IdentityCodeSize(c), d),
                              torch::nn::GELU(), torch::nn::Linear(d, 2 * d)));
    // Start with no effect: scale 1, shift 0.
    torch::NoGradGuard no_grad;
    auto last = identity_mlp[2]->as<torch::nn::Linear>();
    last->weight.zero_();
    last->bias.zero_();
  }
  if (c.identity_rank > 0) {
    identity_projection = register_module(
        "identity_projection",
        torch::nn::Linear(IdentityCodeSize(c), c.identity_rank));
  }
  if (c.vertex_codes > 0) {
    // Zero: no effect until trained.
    vertex_table =
        register_parameter("vertex_table", torch::zeros({c.vertex_codes, d}));
  }
  blocks = register_module("blocks", torch::nn::ModuleList());
  for (int i = 0; i < c.blocks; ++i) {
    BlockOptions bo(d, c.heads);
    bo.mlp_ratio(c.mlp_ratio)
        .attention(c.attention)
        .inducing(c.inducing)
        .query_chunk(c.query_chunk);
    blocks->push_back(Block(bo));
  }
  out_norm = register_module(
      "out_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
  output_mlp = register_module(
      "output_mlp",
      torch::nn::Sequential(torch::nn::Linear(d, d), torch::nn::GELU(),
                            torch::nn::Linear(d, OutputChannels(c))));
  if (c.delta_skip) {
    // Start at delta transfer: the correction is zero until trained.
    torch::NoGradGuard no_grad;
    auto last = output_mlp[2]->as<torch::nn::Linear>();
    last->weight.zero_();
    last->bias.zero_();
  }
}

torch::Tensor ShapeTransformerImpl::VertexCodes(const torch::Tensor& corners,
                                                const torch::Tensor& weights) {
  std::vector<int64_t> rows = corners.sizes().vec();
  rows.push_back(config.width);
  torch::Tensor gathered =
      vertex_table.index_select(0, corners.flatten()).view(rows);
  return (gathered * weights.unsqueeze(-1)).sum(-2);  // [..., D]
}

torch::Tensor ShapeTransformerImpl::EncodeTarget(
    const torch::Tensor& target_features, const torch::Tensor& vertex_code) {
  torch::Tensor f = WithPositionBands(target_features, config.position_bands);
  torch::Tensor code = target_mlp->forward(f);
  if (config.vertex_codes > 0) code = code + vertex_code;
  if (!config.identity_code) return code;
  // [B, N, 3] offsets, [B, N, 1 + 3 + 6 bands] basis: the mean of their
  // outer product over the vertices, [B, 3 * basis].
  torch::Tensor offset = f.narrow(2, 0, 3);
  torch::Tensor basis = torch::cat(
      {torch::ones_like(offset.narrow(2, 0, 1)), f.narrow(2, 3, f.size(2) - 3)},
      2);
  torch::Tensor pooled =
      torch::matmul(basis.transpose(1, 2), offset) / f.size(1);
  torch::Tensor film = identity_mlp->forward(pooled.flatten(1));  // [B, 2D]
  const int64_t d = config.width;
  code = code * (1 + film.narrow(1, 0, d).unsqueeze(1)) +
         film.narrow(1, d, d).unsqueeze(1);
  if (config.identity_rank == 0) return code;
  // z [B, K] rides on every token, so the engine's cache holds it too.
  torch::Tensor z = identity_projection->forward(pooled.flatten(1));
  return torch::cat({code, z.unsqueeze(1).expand({-1, code.size(1), -1})}, 2);
}

torch::Tensor ShapeTransformerImpl::Decode(
    const torch::Tensor& template_features, const torch::Tensor& target_code,
    const torch::Tensor& prior) {
  const int64_t d = config.width, rank = config.identity_rank;
  torch::Tensor input =
      WithPositionBands(template_features, config.position_bands);
  if (config.prior_input) {
    TORCH_CHECK(prior.defined() && prior.size(-1) == 3,
                "prior_input needs the prior's displacement [B, N, 3]");
    input =
        torch::cat({input, prior.expand({input.size(0), input.size(1), 3})}, 2);
  }
  torch::Tensor x = template_mlp->forward(input) + target_code.narrow(2, 0, d);
  for (const auto& block : *blocks) x = block->as<Block>()->forward(x);
  torch::Tensor out = output_mlp->forward(out_norm(x));
  if (!config.delta_skip) return out;
  torch::Tensor delta = template_features.narrow(2, 0, 3);  // [B, N, 3]
  torch::Tensor correction = config.linear_map ? out.narrow(2, 9, 3) : out;
  const double gate_mm = config.correction_gate_mm;
  if (gate_mm > 0) {
    // |T* - T0| in mm from the normalised feature.
    torch::Tensor moved =
        delta.norm(2, -1, /*keepdim=*/true) * config.displacement_scale_mm;
    correction = correction * (1 - torch::exp(-moved / gate_mm));
  }
  TORCH_CHECK(config.identity_prior == 0 ||
                  (prior.defined() && prior.sizes() == delta.sizes()),
              "the model has an identity prior; its displacement [B, N, 3] "
              "is missing or mis-shaped");
  torch::Tensor displacement =
      (config.identity_prior > 0 ? prior : delta) + correction;
  if (config.linear_map) {
    // M d per vertex: [B, N, 3, 3] x [B, N, 3, 1]. Zero where d is, so the
    // gate is not needed on it.
    torch::Tensor m = out.narrow(2, 0, 9);
    if (rank > 0) {
      // M += sum_k z_k G_k: [B, N, K, 9] weighted by z [B or 1, 1, K, 1].
      torch::Tensor g = out.narrow(2, 12, 9 * rank)
                            .reshape({out.size(0), out.size(1), rank, 9});
      torch::Tensor z =
          target_code.narrow(2, d, rank).narrow(1, 0, 1).unsqueeze(-1);
      m = m + (g * z).sum(2);
    }
    m = m.reshape({out.size(0), out.size(1), 3, 3});
    displacement =
        displacement + torch::matmul(m, delta.unsqueeze(-1)).squeeze(-1);
  }
  return displacement;
}

double ForwardFlops(const ModelConfig& c, int64_t n) {
  const double d = c.width, nn = static_cast<double>(n);
  const double encoders = 2 * 2 * (EncoderInputs(c) * d + d * d);
  const double projections = 4 * d * d;
  const double mlp = 2 * d * d * c.mlp_ratio;
  double per_block = 2 * nn * (projections + mlp);
  if (c.attention == "induced") {
    const double m = c.inducing;
    // inducing queries/keys/values and the second attention's q/k/v
    per_block += 8 * m * d * d + 8 * nn * m * d;
  } else {
    per_block += 2 * 2 * nn * nn * d;
  }
  const double output = 2 * nn *
                        (d * d + OutputChannels(c) * d +
                         (c.linear_map ? 9 : 0) + 9 * c.identity_rank);
  const double identity = c.identity_code
                              ? 2 * nn * IdentityCodeSize(c) +
                                    2 * (IdentityCodeSize(c) * d + 2 * d * d) +
                                    2 * nn * 2 * d +
                                    2 * IdentityCodeSize(c) * c.identity_rank
                              : 0;
  const double vertex_codes = c.vertex_codes > 0 ? nn * d : 0;
  const double prior = c.identity_prior > 0 ? 2 * nn * 9 : 0;  // d + A d
  return nn * encoders + c.blocks * per_block + output + identity +
         vertex_codes + prior;
}

double MeasureMatmulGflops(int n, int repeats) {
  torch::NoGradGuard no_grad;
  torch::Tensor a = torch::randn({n, n}), b = torch::randn({n, n});
  torch::Tensor c = torch::matmul(a, b);  // warm-up
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < repeats; ++i) c = torch::matmul(a, b);
  const double s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  return 2.0 * n * n * n * repeats / s / 1e9;
}

}  // namespace nfdt::nn
