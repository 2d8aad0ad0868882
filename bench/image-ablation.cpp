// Does a trained LLM read the images? The expert's windows of the first N episodes of EPISODES
// (rolled out and rebuilt exactly as `edgevln train-backbone` builds its held-out set: reference
// camera and driver settings) are scored teacher-forced by the trainer's forward pass three
// times: as recorded, with every image row set to zero, and with the image rows of each window
// permuted at random among its image positions (the same rows, in the wrong places). A model
// that uses what it sees loses accuracy in the last two; one that reads only the text and its
// own earlier answers does not. TOLERANCE is the expert's (train-backbone --expert-tolerance):
// score a model on the teacher it was trained with.
// Usage: bench-image-ablation LLM VISION EPISODES [N=30] [THREADS=1] [TOLERANCE=0.5]
#include <edgevln/edgevln.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "common/splitmix64.h"
#include "eval/episode-io.h"
#include "eval/evaluator.h"
#include "sim/shortest-path-follower.h"
#include "train/backbone-trainer.h"
#include "train/reference-model.h"
#include "train/window-collection.h"
#include "train/window-sequences.h"

using namespace edgevln;

namespace {

void report(const char* name, const train::EpochStats& s) {
  std::printf("%-22s %8lld labels  loss %.4f  accuracy %.2f %%  keyframes %.2f %% of %lld\n", name,
              static_cast<long long>(s.labels), s.mean_loss, 100.0 * s.accuracy,
              100.0 * s.keyframe_accuracy, static_cast<long long>(s.keyframe_labels));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s LLM VISION EPISODES [N=30] [THREADS=1] [TOLERANCE=0.5]\n",
                 argv[0]);
    return 2;
  }
  try {
    const std::string llm_path = argv[1], vision_path = argv[2], episodes_path = argv[3];
    const int count = argc > 4 ? std::atoi(argv[4]) : 30;
    const int threads = argc > 5 ? std::atoi(argv[5]) : 1;
    train::ExpertOptions expert;
    expert.follower.tolerance_turns = argc > 6 ? std::atof(argv[6]) : 0.5;
    if (count < 1 || threads < 1) throw Error("N and THREADS must be >= 1");
    sim::check_tolerance_turns(expert.follower.tolerance_turns, "TOLERANCE");

    RuntimeOptions runtime;
    runtime.threads = threads;
    auto vision = VisionEncoder::load(vision_path, runtime);
    auto llm = LanguageModel::load(llm_path, LanguageModel::Options{}, runtime);
    const DriverOptions driver_options = train::reference_driver_options();
    const train::WindowSequenceBuilder builder(*llm, driver_options, vision->tokens_per_frame());

    auto episodes = eval::read_episodes(episodes_path).episodes;
    episodes.resize(std::min<size_t>(episodes.size(), static_cast<size_t>(count)));
    eval::EvalOptions rollout;
    rollout.camera = train::reference_camera();
    rollout.progress = false;
    std::vector<train::TrainingSequence> windows;
    train::collect_windows(episodes, *vision, nullptr, expert, builder, rollout, "", false,
                           &windows);

    train::TrainerOptions options;
    options.threads = threads;
    options.candidates = builder.candidate_tokens();
    auto trainer = train::BackboneTrainer::create(llm_path, options);
    std::printf("%s: %zu expert windows of %zu episodes of %s\n", llm_path.c_str(), windows.size(),
                episodes.size(), episodes_path.c_str());
    report("as recorded", trainer->evaluate(windows));

    auto zeroed = windows;
    for (auto& w : zeroed) std::fill(w.image_rows.begin(), w.image_rows.end(), 0.0f);
    report("images zeroed", trainer->evaluate(zeroed));

    const auto dim = static_cast<size_t>(llm->embedding_dim());
    auto permuted = windows;
    uint64_t state = 1;
    for (auto& w : permuted) {
      const size_t rows = w.image_rows.size() / dim;
      const std::vector<float> original = w.image_rows;
      std::vector<size_t> order(rows);
      for (size_t i = 0; i < rows; ++i) order[i] = i;
      for (size_t i = rows; i > 1; --i) std::swap(order[i - 1], order[splitmix64(&state) % i]);
      for (size_t r = 0; r < rows; ++r)
        std::copy_n(original.begin() + static_cast<std::ptrdiff_t>(order[r] * dim), dim,
                    w.image_rows.begin() + static_cast<std::ptrdiff_t>(r * dim));
    }
    report("image rows permuted", trainer->evaluate(permuted));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
