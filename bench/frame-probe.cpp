// How much does one frame tell about the expert's next action? From the expert windows of
// N_TRAIN train episodes, every chunk's first action becomes a short sequence: the image rows of
// the frame the driver had just given (its latest frame) and the text after it up to the answer
// header, exactly as in the window, labelled with the expert's action. A fresh copy of INIT_LLM
// is trained on those for EPOCHS epochs and scored on the same kind of sequences from the first
// N_VAL episodes of VAL_EPISODES; the same again with every image row zeroed (the action prior
// alone). The gap is what a frame, through this tower and this LLM, can tell; the window-trained
// models' image ablation (bench-image-ablation) shows how much of it they use.
// Usage: bench-frame-probe INIT_LLM VISION TRAIN_EPISODES VAL_EPISODES [N_TRAIN=300]
//        [N_VAL=50] [EPOCHS=3] [TOLERANCE=0.5]
#include <edgevln/edgevln.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "eval/episode-io.h"
#include "train/backbone-trainer.h"
#include "train/reference-model.h"
#include "train/window-collection.h"
#include "train/window-sequences.h"

using namespace edgevln;

namespace {

// The chunk-opening labels of `windows`, each with only its latest frame before it.
std::vector<train::TrainingSequence> latest_frame_sequences(
    const std::vector<train::TrainingSequence>& windows, int32_t end_token, int frame_rows,
    size_t dim) {
  std::vector<train::TrainingSequence> out;
  for (const auto& w : windows) {
    for (size_t i = 0; i < w.labels.size(); ++i) {
      if (w.labels[i] == end_token || (i > 0 && w.labels[i - 1] != end_token)) continue;
      const int p = w.label_positions[i];
      int last_image = p;
      while (last_image >= 0 && w.tokens[static_cast<size_t>(last_image)] != -1) --last_image;
      if (last_image < frame_rows - 1) continue;
      const auto rows_before =
          static_cast<size_t>(std::count(w.tokens.begin(), w.tokens.begin() + last_image + 1, -1));
      train::TrainingSequence s;
      s.tokens.assign(static_cast<size_t>(frame_rows), -1);
      s.image_rows.assign(
          w.image_rows.begin() + static_cast<std::ptrdiff_t>((rows_before - frame_rows) * dim),
          w.image_rows.begin() + static_cast<std::ptrdiff_t>(rows_before * dim));
      s.tokens.insert(s.tokens.end(), w.tokens.begin() + last_image + 1, w.tokens.begin() + p + 1);
      s.label_positions = {static_cast<int>(s.tokens.size()) - 1};
      s.labels = {w.labels[i]};
      out.push_back(std::move(s));
    }
  }
  return out;
}

std::vector<train::TrainingSequence> blind(std::vector<train::TrainingSequence> set) {
  for (auto& s : set) std::fill(s.image_rows.begin(), s.image_rows.end(), 0.0f);
  return set;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr,
                 "usage: %s INIT_LLM VISION TRAIN_EPISODES VAL_EPISODES [N_TRAIN=300] [N_VAL=50] "
                 "[EPOCHS=3] [TOLERANCE=0.5]\n",
                 argv[0]);
    return 2;
  }
  try {
    const std::string llm_path = argv[1], vision_path = argv[2];
    const int n_train = argc > 5 ? std::atoi(argv[5]) : 300;
    const int n_val = argc > 6 ? std::atoi(argv[6]) : 50;
    const int epochs = argc > 7 ? std::atoi(argv[7]) : 3;
    train::ExpertOptions expert;
    expert.follower.tolerance_turns = argc > 8 ? std::atof(argv[8]) : 0.5;
    if (n_train < 1 || n_val < 1 || epochs < 1) throw Error("N_TRAIN, N_VAL, EPOCHS must be >= 1");
    if (!(expert.follower.tolerance_turns >= 0.5 && expert.follower.tolerance_turns <= 3.0))
      throw Error(std::string("TOLERANCE is ") + argv[8] + ", expected 0.5..3 turns");

    RuntimeOptions runtime;
    runtime.threads = 1;
    auto vision = VisionEncoder::load(vision_path, runtime);
    auto llm = LanguageModel::load(llm_path, LanguageModel::Options{}, runtime);
    const train::WindowSequenceBuilder builder(*llm, train::reference_driver_options(),
                                               vision->tokens_per_frame());
    eval::EvalOptions rollout;
    rollout.camera = train::reference_camera();
    rollout.progress = false;
    auto sequences_of = [&](const char* path, int count) {
      auto episodes = eval::read_episodes(path).episodes;
      episodes.resize(std::min<size_t>(episodes.size(), static_cast<size_t>(count)));
      std::vector<train::TrainingSequence> windows;
      train::collect_windows(episodes, *vision, nullptr, expert, builder, rollout, path, true,
                             &windows);
      return latest_frame_sequences(windows, builder.candidate_tokens().back(),
                                    vision->tokens_per_frame(),
                                    static_cast<size_t>(llm->embedding_dim()));
    };
    const auto train_set = sequences_of(argv[3], n_train);
    const auto val_set = sequences_of(argv[4], n_val);
    const int32_t forward = builder.action_token(Action::Forward);
    const auto forwards = std::count_if(val_set.begin(), val_set.end(),
                                        [&](const auto& s) { return s.labels[0] == forward; });
    std::printf("%zu train and %zu held-out chunk openings; always forward: %.2f %%\n",
                train_set.size(), val_set.size(),
                100.0 * double(forwards) / double(val_set.size()));

    for (const bool with_frames : {true, false}) {
      train::TrainerOptions options;
      options.threads = 1;
      options.candidates = builder.candidate_tokens();
      options.optimizer.learning_rate = 1e-3f;
      options.optimizer.clip_norm = 1.0f;
      options.accumulation = 8;
      auto trainer = train::BackboneTrainer::create(llm_path, options);
      const auto train_input = with_frames ? train_set : blind(train_set);
      const auto val_input = with_frames ? val_set : blind(val_set);
      for (int e = 0; e < epochs; ++e) {
        const auto t = trainer->train_epoch(train_input);
        const auto v = trainer->evaluate(val_input);
        std::printf("%-12s epoch %d: train loss %.4f acc %.2f %%  held-out loss %.4f acc %.2f %%\n",
                    with_frames ? "latest frame" : "no frame", e + 1, t.mean_loss,
                    100.0 * t.accuracy, v.mean_loss, 100.0 * v.accuracy);
        std::fflush(stdout);
      }
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench-frame-probe: %s\n", e.what());
    return 1;
  }
}
