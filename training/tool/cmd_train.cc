// nfdt train: trains the shape transformer on a dataset folder.

#include <cstdio>
#include <string>
#include <vector>

#include "absl/strings/str_join.h"
#include "core/io/mesh_io.h"
#include "training/tool/cli.h"
#include "training/trainer/trainer.h"

namespace nfdt::tool {
namespace {

int RunTrain(const std::vector<std::string>& args) {
  trainer::TrainerOptions o;
  std::string rig_path, sheet_path, seed_text = "1";
  int seed = 1;
  bool quiet = false;
  FlagSet flags("nfdt train",
                "Trains the shape transformer (L2 loss, Adam, cosine LR) on a "
                "dataset and writes a model file, a CSV log and a PNG plot.");
  flags.String("dataset", &o.dataset_dir,
               "dataset folder (nfdt datagen output)", true);
  flags.String("out", &o.output_path, "model file to write", true);
  flags.String("template-rig", &rig_path,
               "template rig stored in the model (GLB or OBJ folder); default: "
               "the dataset's template neutral without shapes");
  flags.Int("epochs", &o.epochs, "epochs (0: write the untrained model)");
  flags.Int("stop-after", &o.stop_after_epochs,
            "stop after this many epochs of the schedule (resume later)");
  flags.Int("samples-per-epoch", &o.samples_per_epoch,
            "training samples drawn per epoch (0: all)");
  flags.Int("batch", &o.batch_size, "samples per step");
  flags.Int("vertex-subset", &o.vertex_subset,
            "random vertices per training sample (0: all)");
  flags.Double("vertex-subset-moving", &o.vertex_subset_moving,
               "fraction of the vertex subset drawn in proportion to how far "
               "the sample's template side moves there (a whole head is "
               "mostly still), the rest uniformly (0: all uniform)");
  flags.Double("consensus-fraction", &o.consensus_fraction,
               "fraction of samples whose template side is the mean T* of "
               "their prompt over the training subjects (a database whose "
               "people performed one prompt list)");
  flags.Int("consensus-min-subjects", &o.consensus_min_subjects,
            "training subjects a prompt name needs for a consensus");
  flags.String(
      "prompt-sheet", &sheet_path,
      "the capture session's prompt sheet (JSON, DATABASE/prompts.json "
      "from nfdt synth): a prompt's consensus is then the template "
      "rig (--template-rig) posed by its weights");
  flags.Double("mirror-fraction", &o.mirror_fraction,
               "fraction of training samples flipped left to right through "
               "the template's vertex mirror map (needs a symmetric "
               "template)");
  flags.Double("lr", &o.learning_rate, "peak learning rate (Adam)");
  flags.Double("final-lr", &o.final_learning_rate_fraction,
               "cosine decay floor, as a fraction of --lr");
  flags.Int("warmup", &o.warmup_steps, "linear warm-up steps");
  flags.Double("weight-decay", &o.weight_decay, "Adam L2 penalty");
  flags.Double("weight-average", &o.weight_average_decay,
               "keep a moving average of the weights with this decay per "
               "step (0.999: about the last 1000 steps) and write it as the "
               "model (0: the last weights)");
  flags.Int("seed", &seed, "random seed (initialisation, sampling)");
  flags.String("device", &o.device, "cpu, cuda or cuda:N");
  flags.Int("threads", &o.threads, "CPU threads (0: all)");
  flags.Int("width", &o.model.width, "token width D (paper: 256)");
  flags.Int("blocks", &o.model.blocks, "transformer blocks B (paper: 4)");
  flags.Int("heads", &o.model.heads, "attention heads");
  flags.Int("mlp-ratio", &o.model.mlp_ratio, "block MLP hidden width / D");
  flags.String("attention", &o.model.attention, "full (paper) or induced");
  flags.Int("inducing", &o.model.inducing,
            "inducing tokens m of induced attention");
  flags.Int("query-chunk", &o.model.query_chunk, "queries per attention chunk");
  flags.Bool(
      "delta-skip", &o.model.delta_skip,
      "predict a correction to delta transfer (untrained = delta transfer)");
  flags.Int("position-bands", &o.model.position_bands,
            "Fourier bands of the positions fed to the encoders (0: raw "
            "positions)");
  flags.Double("correction-gate", &o.model.correction_gate_mm,
               "with --delta-skip: scale the correction by 1 - exp(-|T*-T0| / "
               "this), mm (0: no gate)");
  flags.Bool("linear-map", &o.model.linear_map,
             "with --delta-skip: also predict a 3x3 map M per vertex, "
             "prediction = d + M d + correction (d = T* - T0)");
  flags.Bool("identity-code", &o.model.identity_code,
             "give every target token a global code of the whole target "
             "neutral (FiLM)");
  flags.Int("identity-rank", &o.model.identity_rank,
            "with --linear-map --identity-code: add to the map a part linear "
            "in a projected identity code of this many numbers (0: off)");
  flags.Bool("vertex-codes", &o.vertex_codes,
             "add a learned code per template vertex to the target tokens "
             "(detail finer than the position bands draw)");
  flags.Int("identity-prior", &o.model.identity_prior,
            "with --delta-skip: fit a closed-form identity prior of this rank "
            "(principal components of the training neutrals; a per-vertex "
            "map linear in them) before training; the network corrects it "
            "(0: off)");
  flags.Bool("prior-input", &o.model.prior_input,
             "with --identity-prior: the template MLP also reads the prior's "
             "displacement (the network sees what it corrects)");
  flags.Double("identity-prior-ridge", &o.identity_prior_ridge_mm2,
               "ridge penalty of the identity prior's fit, mm^2 per sample");
  flags.Double("displacement-scale", &o.model.displacement_scale_mm,
               "input/output displacement unit, mm");
  flags.Double("position-scale", &o.model.position_scale_mm,
               "position unit, mm");
  flags.Int("validation-samples", &o.validation_samples,
            "held-out samples validated per epoch (0: all)");
  flags.Int("validation-vertices", &o.validation_vertices,
            "vertices per validation sample (0: all)");
  flags.String("checkpoint", &o.checkpoint_path,
               "checkpoint file (default OUT.ckpt)");
  flags.Bool("resume", &o.resume,
             "continue from the checkpoint when it exists (same dataset, "
             "model and schedule flags)");
  flags.String("log", &o.log_csv_path, "CSV log (default OUT.csv)");
  flags.String("plot", &o.plot_png_path, "PNG plot (default OUT.png)");
  flags.String("notes", &o.notes, "free text stored in the model's provenance");
  flags.Bool("quiet", &quiet, "no progress line");
  if (int rc = ParseOrExit(flags, args); rc >= 0) return rc;
  o.seed = static_cast<uint64_t>(seed);
  if (!rig_path.empty()) {
    absl::StatusOr<Rig> rig = ReadRig(rig_path);
    if (!rig.ok()) return Fail(rig.status());
    o.template_rig = *std::move(rig);
  }
  if (!sheet_path.empty() && rig_path.empty())
    return Fail(absl::InvalidArgumentError(
        "--prompt-sheet poses the template rig: give it with --template-rig"));
  if (!sheet_path.empty()) {
    absl::StatusOr<PromptSheet> sheet = ReadPromptSheet(sheet_path);
    if (!sheet.ok()) return Fail(sheet.status());
    o.prompt_sheet = *std::move(sheet);
  }
  if (absl::Status v = o.Validate(); !v.ok()) return FailFlags(v, "train");
  if (o.notes.empty()) o.notes = "nfdt train " + absl::StrJoin(args, " ");
  if (!quiet) o.progress = TerminalProgress();
  absl::StatusOr<trainer::TrainerSummary> s = trainer::Train(o);
  if (!s.ok()) {
    std::fputc('\n', stderr);
    return Fail(s.status());
  }
  std::printf("%s\n", s->BriefReport().c_str());
  const bool own = s->consensus_prompts > 0;
  std::printf("epoch  train_rms_mm  validation_mm  %slr\n",
              own ? "own_tstar_mm  " : "");
  for (const auto& r : s->history) {
    std::printf("%5d  %12.4f  %13.4f  ", r.epoch, r.train_rms_mm,
                r.validation_error_mm);
    if (own) std::printf("%12.4f  ", r.validation_own_mm);
    std::printf("%.3g\n", r.learning_rate);
  }
  std::printf("wrote %s\n", o.output_path.c_str());
  return kExitOk;
}

}  // namespace

NFDT_REGISTER_COMMAND("train", "train the shape transformer on a dataset",
                      RunTrain);

}  // namespace nfdt::tool
