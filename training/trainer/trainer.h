// Training the shape transformer on a dataset folder (core/datagen/dataset.h):
// L2 loss on the predicted deformed target, Adam with warm-up and cosine
// learning-rate decay, random vertex subsets, validation in millimetres on the
// held-out subjects every epoch, checkpoints and resume, a CSV log and a PNG
// plot. Options in, Summary out; deterministic for a seed on a given device
// and thread count.
//
//   TrainerOptions o;  o.dataset_dir = "data/dataset";  o.output_path =
//   "m.nfdt"; NFDT_ASSIGN_OR_RETURN(TrainerSummary s, Train(o));
//   std::puts(s.BriefReport().c_str());
#ifndef NFDT_TRAINING_TRAINER_TRAINER_H_
#define NFDT_TRAINING_TRAINER_TRAINER_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/base/progress.h"
#include "core/geometry/mesh.h"
#include "core/io/prompt_sheet.h"
#include "core/nn/identity_prior.h"
#include "core/nn/model_config.h"

namespace nfdt::trainer {

struct TrainerOptions {
  std::string dataset_dir;  // dataset folder (manifest.json + shards)
  std::string output_path;  // the model file written at the end
  // The template rig stored in the model (neutral + named shapes, for
  // GetInfo / TransferBlendshapes). Its neutral must have the dataset's
  // template topology. Empty neutral: the dataset's template, no shapes.
  Rig template_rig;

  nn::ModelConfig model;  // center_mm is filled from the template
  // Give the model a learned code per template vertex: sets
  // model.vertex_codes to the template's vertex count (see ModelConfig).
  bool vertex_codes = false;
  int epochs = 200;  // 0: writes the untrained (initialised) model
  // Stop after this many epochs of the `epochs`-long schedule (0: run to the
  // end); the checkpoint then lets --resume finish the same schedule.
  int stop_after_epochs = 0;
  int samples_per_epoch = 0;  // training samples drawn per epoch (0: all)
  int batch_size = 8;
  int vertex_subset = 0;  // random vertices per sample (0: all)
  // Fraction of each sample's vertex subset drawn with probability in
  // proportion to how far its template side moves there (|T - T0| in mm,
  // the side the sample trains with), without replacement; the rest of the
  // subset uniformly from the other vertices. On a whole head most of the
  // template is still, and a uniform subset puts about a third of its
  // tokens on the face. 0: uniform (the random stream as without it).
  double vertex_subset_moving = 0;
  // Fraction of training samples whose template side is their prompt's
  // consensus instead of their own T*: the mean T* over the training subjects'
  // static samples of the same name (a capture database whose people were
  // asked for the same expressions). Datagen's T* keeps the part of a
  // person's way of moving that the template's blendshapes can imitate, so a
  // network trained on it alone passes that part through instead of learning
  // it from the neutral; with the consensus in, the template side is what
  // the template does and the person's own motion has to come from S0, as at
  // inference. Names held by fewer than `consensus_min_subjects` training
  // subjects, and sequence frames, keep their own T*. Validation then takes
  // the consensus too (held-out people, the template side what the template
  // does: the situation at inference).
  double consensus_fraction = 0;
  int consensus_min_subjects = 10;
  // The capture session's prompt sheet (core/io/prompt_sheet.h): with it,
  // a prompt's consensus is the template rig posed by the sheet's weights
  // (how the template itself performs the prompt) instead of the mean T*
  // (how the training people do, projected: the population's way, not the
  // template's). Names not on the sheet keep the mean T*. Needs
  // consensus_fraction > 0 and a template_rig with every shape it names.
  PromptSheet prompt_sheet;
  // Fraction of training samples flipped left to right (x about the
  // template's mid-plane) through the template's vertex mirror map: the
  // mirrored person is another identity doing the mirrored expression, so the
  // training people count twice. Needs a left-right symmetric template (each
  // vertex's mirror image within a median edge of a template vertex,
  // the map its own inverse); FAILED_PRECONDITION otherwise.
  double mirror_fraction = 0;
  // With model.identity_prior > 0 (the rank K): the ridge penalty of its
  // closed-form fit, mm^2 per training sample (nn::IdentityPriorOptions).
  // The prior is fitted on the training split before the first step (and
  // again, identically, on --resume), each sample with the template side
  // the network sees most: its consensus when consensus training is on.
  double identity_prior_ridge_mm2 = 0.01;
  double learning_rate = 1e-3;
  double final_learning_rate_fraction = 0.05;  // cosine decay to lr * this
  int warmup_steps = 100;
  double weight_decay = 0;
  // > 0: the model file holds an exponential moving average of the weights
  // with this decay per step, and validation measures it
  // (nn::LearnerOptions::weight_average_decay). 0: the last weights.
  double weight_average_decay = 0;
  uint64_t seed = 1;
  std::string device = "cpu";
  int threads = 0;  // CPU threads (0: all)

  int validation_samples = 64;  // held-out samples per validation (0: all)
  int validation_vertices = 0;  // vertices per validation sample (0: all)

  // Checkpoint after every epoch (default: output_path + ".ckpt"); resume
  // continues from it (same dataset, model config and schedule: epochs,
  // sampling, learning rate, seed...; device and threads may change).
  std::string checkpoint_path;
  bool resume = false;
  std::string log_csv_path;   // default: output_path + ".csv"
  std::string plot_png_path;  // default: output_path + ".png"
  std::string notes;          // stored in the model's provenance

  ProgressCallback progress;  // per step and per epoch; may be empty

  absl::Status Validate() const;
};

struct EpochRecord {
  int epoch = 0;            // 1-based
  long long steps = 0;      // total optimizer steps so far
  double train_rms_mm = 0;  // sqrt of the mean training loss, millimetres
  double validation_error_mm = -1;  // mean per-vertex error on held-out
  // With consensus training, the same held-out samples with their own T*
  // (the paper's pairs protocol); -1 otherwise.
  double validation_own_mm = -1;
  double learning_rate = 0;  // at the epoch's end
  double seconds = 0;        // wall-clock since the run (or resume) started
};

struct TrainerSummary {
  int epochs_run = 0;    // epochs done in this call
  int epochs_total = 0;  // epochs in the model (resume included)
  long long steps = 0;
  int train_subjects = 0, heldout_subjects = 0;
  int train_samples = 0, heldout_samples = 0;
  int template_vertices = 0;
  int consensus_prompts = 0;  // prompts with a consensus template side
  int sheet_prompts = 0;      // of them, posed from the prompt sheet
  long long parameters = 0;
  double initial_validation_error_mm = -1;  // before any training
  double final_validation_error_mm = -1;
  double seconds = 0;
  double samples_per_second = 0;
  // The identity prior's fit (rank 0: none).
  nn::IdentityPriorSummary prior;
  std::vector<EpochRecord> history;
  std::string BriefReport() const;
};

absl::StatusOr<TrainerSummary> Train(const TrainerOptions& options);

}  // namespace nfdt::trainer

#endif  // NFDT_TRAINING_TRAINER_TRAINER_H_
