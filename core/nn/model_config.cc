#include "core/nn/model_config.h"

#include <map>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace nfdt::nn {

absl::Status ModelConfig::Validate() const {
  auto bad = [](const std::string& field, const std::string& why) {
    return absl::InvalidArgumentError(
        absl::StrCat("model config: ", field, " ", why));
  };
  if (width < 4 || width > 4096) return bad("width", "must be in [4, 4096]");
  if (blocks < 0 || blocks > 64) return bad("blocks", "must be in [0, 64]");
  if (heads < 1 || width % heads != 0)
    return bad("heads", absl::StrCat("must divide width ", width));
  if (mlp_ratio < 1 || mlp_ratio > 16)
    return bad("mlp_ratio", "must be in [1, 16]");
  if (attention != "full" && attention != "induced")
    return bad("attention",
               absl::StrCat("must be full or induced, not '", attention, "'"));
  if (inducing < 1 || inducing > 4096)
    return bad("inducing", "must be in [1, 4096]");
  if (query_chunk < 16) return bad("query_chunk", "must be >= 16");
  if (!(displacement_scale_mm > 0))
    return bad("displacement_scale_mm", "must be > 0");
  if (!(position_scale_mm > 0)) return bad("position_scale_mm", "must be > 0");
  if (!(correction_gate_mm >= 0) || correction_gate_mm > 1000)
    return bad("correction_gate_mm", "must be in [0, 1000]");
  if (position_bands < 0 || position_bands > 12)
    return bad("position_bands", "must be in [0, 12]");
  if (correction_gate_mm > 0 && !delta_skip)
    return bad("correction_gate_mm", "needs delta_skip");
  if (linear_map && !delta_skip) return bad("linear_map", "needs delta_skip");
  if (identity_rank < 0 || identity_rank > 256)
    return bad("identity_rank", "must be in [0, 256]");
  if (identity_rank > 0 && !(linear_map && identity_code))
    return bad("identity_rank", "needs linear_map and identity_code");
  if (vertex_codes < 0 || vertex_codes > 10'000'000)
    return bad("vertex_codes", "must be in [0, 10000000]");
  if (identity_prior < 0 || identity_prior > 1024)
    return bad("identity_prior", "must be in [0, 1024]");
  if (identity_prior > 0 && !delta_skip)
    return bad("identity_prior", "needs delta_skip");
  if (prior_input && identity_prior == 0)
    return bad("prior_input", "needs identity_prior");
  return absl::OkStatus();
}

std::string ModelConfig::AttentionLabel() const {
  return attention == "induced" ? absl::StrCat("induced(", inducing, ")")
                                : attention;
}

std::string ModelConfig::Serialize() const {
  return absl::StrFormat(
      "width=%d\nblocks=%d\nheads=%d\nmlp_ratio=%d\nattention=%s\n"
      "inducing=%d\nquery_chunk=%d\ndelta_skip=%d\n"
      "displacement_scale_mm=%.17g\nposition_scale_mm=%.17g\n"
      "center_mm=%.17g,%.17g,%.17g\ncorrection_gate_mm=%.17g\n"
      "position_bands=%d\n%s%s%s%s%s%s",
      width, blocks, heads, mlp_ratio, attention, inducing, query_chunk,
      delta_skip ? 1 : 0, displacement_scale_mm, position_scale_mm,
      center_mm[0], center_mm[1], center_mm[2], correction_gate_mm,
      position_bands,
      // Written only when on, so a model without them stays readable by
      // builds that predate the keys (a fleet upgrading servers gradually).
      linear_map ? "linear_map=1\n" : "",
      identity_code ? "identity_code=1\n" : "",
      identity_rank > 0 ? absl::StrCat("identity_rank=", identity_rank, "\n")
                        : "",
      vertex_codes > 0 ? absl::StrCat("vertex_codes=", vertex_codes, "\n") : "",
      identity_prior > 0 ? absl::StrCat("identity_prior=", identity_prior, "\n")
                         : "",
      prior_input ? "prior_input=1\n" : "");
}

absl::StatusOr<ModelConfig> ModelConfig::Parse(const std::string& text) {
  ModelConfig c;
  for (absl::string_view line : absl::StrSplit(text, '\n', absl::SkipEmpty())) {
    std::vector<std::string> kv = absl::StrSplit(line, absl::MaxSplits('=', 1));
    if (kv.size() != 2)
      return absl::InvalidArgumentError(
          absl::StrCat("model config: malformed line '", line, "'"));
    const std::string& key = kv[0];
    const std::string& value = kv[1];
    auto to_int = [&](int* out) -> absl::Status {
      if (!absl::SimpleAtoi(value, out))
        return absl::InvalidArgumentError(
            absl::StrCat("model config: ", key, " is not an integer: ", value));
      return absl::OkStatus();
    };
    auto to_double = [&](absl::string_view v, double* out) -> absl::Status {
      if (!absl::SimpleAtod(v, out))
        return absl::InvalidArgumentError(
            absl::StrCat("model config: ", key, " is not a number: ", v));
      return absl::OkStatus();
    };
    absl::Status s;
    if (key == "width")
      s = to_int(&c.width);
    else if (key == "blocks")
      s = to_int(&c.blocks);
    else if (key == "heads")
      s = to_int(&c.heads);
    else if (key == "mlp_ratio")
      s = to_int(&c.mlp_ratio);
    else if (key == "attention")
      c.attention = value;
    else if (key == "inducing")
      s = to_int(&c.inducing);
    else if (key == "query_chunk")
      s = to_int(&c.query_chunk);
    else if (key == "delta_skip") {
      int v = 0;
      s = to_int(&v);
      c.delta_skip = v != 0;
    } else if (key == "displacement_scale_mm")
      s = to_double(value, &c.displacement_scale_mm);
    else if (key == "position_scale_mm")
      s = to_double(value, &c.position_scale_mm);
    else if (key == "correction_gate_mm")  // absent in older files: no gate
      s = to_double(value, &c.correction_gate_mm);
    else if (key == "position_bands")  // absent in older files: 0
      s = to_int(&c.position_bands);
    else if (key == "linear_map") {  // absent in older files: false
      int v = 0;
      s = to_int(&v);
      c.linear_map = v != 0;
    } else if (key == "identity_code") {  // absent in older files: false
      int v = 0;
      s = to_int(&v);
      c.identity_code = v != 0;
    } else if (key == "identity_rank") {  // absent in older files: 0
      s = to_int(&c.identity_rank);
    } else if (key == "vertex_codes") {  // absent in older files: 0
      s = to_int(&c.vertex_codes);
    } else if (key == "identity_prior") {  // absent in older files: 0
      s = to_int(&c.identity_prior);
    } else if (key == "prior_input") {  // absent in older files: false
      int v = 0;
      s = to_int(&v);
      c.prior_input = v != 0;
    } else if (key == "center_mm") {
      std::vector<std::string> xyz = absl::StrSplit(value, ',');
      if (xyz.size() != 3)
        return absl::InvalidArgumentError(
            "model config: center_mm needs three comma-separated numbers");
      for (int i = 0; i < 3 && s.ok(); ++i)
        s = to_double(xyz[i], &c.center_mm[i]);
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat("model config: unknown key '", key, "'"));
    }
    if (!s.ok()) return s;
  }
  absl::Status valid = c.Validate();
  if (!valid.ok()) return valid;
  return c;
}

}  // namespace nfdt::nn
