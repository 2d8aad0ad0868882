// How much does one frame tell, through this tower and this LLM? Every sequence is one frame
// and text up to the answer header, labelled with one action token. A fresh copy of INIT_LLM
// is trained on those from N_TRAIN train episodes for EPOCHS epochs and scored on the same kind
// of sequences from the first N_VAL episodes of VAL_EPISODES; then the same again with every
// image row zeroed (the label prior alone). The gap is what a frame can tell about the label.
// LABEL `expert`: every chunk opening of the expert's windows, its latest frame's rows and the
//   text after them, with the expert's action. That also depends on the route, which no frame
//   shows.
// LABEL `free-space[:METRES]`: 16 seeded random poses per episode in its house, each frame a
//   sequence shaped as one later turn, labelled by the depth it was rendered with
//   (train/free-space-frames.h: FORWARD when nothing is nearer ahead than METRES, default 2.5,
//   else the turn towards the more open half). Only the frame decides it, so it tests whether
//   the tokens show walls and furniture at all.
// Before the LLM, a linear reader: ridge regressions of the one-hot label on a frame's image
// rows, scored by their argmax on the held-out frames; what it reads, the tokens hold linearly.
// EPOCHS 0 runs the linear reader alone.
// Usage: bench-frame-probe INIT_LLM VISION TRAIN_EPISODES VAL_EPISODES [N_TRAIN=300]
//        [N_VAL=50] [EPOCHS=3] [TOLERANCE=0.5] [LABEL=expert|free-space[:METRES]]
#include <edgevln/edgevln.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "eval/episode-io.h"
#include "sim/camera.h"
#include "sim/shortest-path-follower.h"
#include "train/backbone-trainer.h"
#include "train/free-space-frames.h"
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

// Solves A x = b in place for a symmetric positive definite A (n x n, row-major), several
// right-hand sides (b is n x m), by Cholesky.
void cholesky_solve(std::vector<double>& a, std::vector<double>& b, size_t n, size_t m) {
  for (size_t j = 0; j < n; ++j) {
    double d = a[j * n + j];
    for (size_t k = 0; k < j; ++k) d -= a[j * n + k] * a[j * n + k];
    if (!(d > 0)) throw Error("linear reader: the Gram matrix is not positive definite");
    const double l = std::sqrt(d);
    a[j * n + j] = l;
    for (size_t i = j + 1; i < n; ++i) {
      double v = a[i * n + j];
      for (size_t k = 0; k < j; ++k) v -= a[i * n + k] * a[j * n + k];
      a[i * n + j] = v / l;
    }
  }
  for (size_t c = 0; c < m; ++c) {
    for (size_t i = 0; i < n; ++i) {  // L y = b
      double v = b[i * m + c];
      for (size_t k = 0; k < i; ++k) v -= a[i * n + k] * b[k * m + c];
      b[i * m + c] = v / a[i * n + i];
    }
    for (size_t i = n; i-- > 0;) {  // L^T x = y
      double v = b[i * m + c];
      for (size_t k = i + 1; k < n; ++k) v -= a[k * n + i] * b[k * m + c];
      b[i * m + c] = v / a[i * n + i];
    }
  }
}

// The linear reader (see the header comment): for each relative ridge strength, the held-out
// accuracy of argmax over one-vs-rest regressions on [image rows, 1].
void print_linear_reader(const std::vector<train::TrainingSequence>& train_set,
                         const std::vector<train::TrainingSequence>& val_set,
                         const std::vector<int32_t>& classes) {
  const size_t n = train_set.front().image_rows.size() + 1, m = classes.size();
  auto features = [&](const train::TrainingSequence& s, std::vector<double>* x) {
    x->assign(s.image_rows.begin(), s.image_rows.end());
    x->push_back(1.0);
  };
  auto class_of = [&](int32_t token) {
    return static_cast<size_t>(std::find(classes.begin(), classes.end(), token) - classes.begin());
  };
  std::vector<double> gram(n * n, 0.0), rhs(n * m, 0.0), x;
  for (const auto& s : train_set) {
    features(s, &x);
    const size_t c = class_of(s.labels[0]);
    for (size_t i = 0; i < n; ++i) {
      double* row = &gram[i * n];
      const double xi = x[i];
      for (size_t j = 0; j <= i; ++j) row[j] += xi * x[j];
      if (c < m) rhs[i * m + c] += xi;
    }
  }
  double mean_diagonal = 0;
  for (size_t i = 0; i < n; ++i) mean_diagonal += gram[i * n + i] / double(n);
  for (const double strength : {1e-2, 1e-1, 1.0}) {
    std::vector<double> a = gram, w = rhs;
    for (size_t i = 0; i < n; ++i) a[i * n + i] += strength * mean_diagonal;
    cholesky_solve(a, w, n, m);
    size_t right = 0;
    for (const auto& s : val_set) {
      features(s, &x);
      size_t best = 0;
      double best_score = -1e300;
      for (size_t c = 0; c < m; ++c) {
        double score = 0;
        for (size_t i = 0; i < n; ++i) score += x[i] * w[i * m + c];
        if (score > best_score) best_score = score, best = c;
      }
      right += classes[best] == s.labels[0];
    }
    std::printf("linear reader, ridge %.0e: held-out acc %.2f %%\n", strength,
                100.0 * double(right) / double(val_set.size()));
    std::fflush(stdout);
  }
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
                 "[EPOCHS=3] [TOLERANCE=0.5] [LABEL=expert|free-space[:METRES]]\n",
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
    const std::string label = argc > 9 ? argv[9] : "expert";
    if (n_train < 1 || n_val < 1 || epochs < 0)
      throw Error("N_TRAIN and N_VAL must be >= 1, EPOCHS >= 0 (0: the linear reader only)");
    const bool free_space = label.rfind("free-space", 0) == 0;
    double free_ahead_m = 2.5;
    if (free_space && label.size() > 10) {
      char* end = nullptr;
      free_ahead_m = label[10] == ':' ? std::strtod(label.c_str() + 11, &end) : 0.0;
      if (end == nullptr || *end != '\0' || !(free_ahead_m > 0))
        throw Error("LABEL is " + label + ", expected free-space:METRES with METRES > 0");
    }
    if (!free_space && label != "expert")
      throw Error("LABEL is " + label + ", expected expert or free-space[:METRES]");
    sim::check_tolerance_turns(expert.follower.tolerance_turns, "TOLERANCE");

    RuntimeOptions runtime;
    runtime.threads = 1;
    auto vision = VisionEncoder::load(vision_path, runtime);
    auto llm = LanguageModel::load(llm_path, LanguageModel::Options{}, runtime);
    const train::WindowSequenceBuilder builder(*llm, train::reference_driver_options(),
                                               vision->tokens_per_frame());
    eval::EvalOptions rollout;
    rollout.camera = train::reference_camera();
    rollout.progress = false;
    auto sequences_of = [&](const char* path, int count, uint64_t seed) {
      auto episodes = eval::read_episodes(path).episodes;
      episodes.resize(std::min<size_t>(episodes.size(), static_cast<size_t>(count)));
      if (episodes.empty()) throw Error(std::string(path) + ": no episodes");
      if (free_space) {
        train::FreeSpaceOptions poses;
        poses.free_ahead_m = free_ahead_m;
        poses.seed = seed;
        return train::free_space_sequences(episodes, *vision, builder, rollout.camera, poses,
                                           false);
      }
      std::vector<train::TrainingSequence> windows;
      train::collect_windows(episodes, *vision, nullptr, expert, builder, rollout, path, true,
                             &windows);
      return latest_frame_sequences(windows, builder.candidate_tokens().back(),
                                    vision->tokens_per_frame(),
                                    static_cast<size_t>(llm->embedding_dim()));
    };
    const auto train_set = sequences_of(argv[3], n_train, 1);
    const auto val_set = sequences_of(argv[4], n_val, 2);
    if (train_set.empty() || val_set.empty()) throw Error("no labels to train on or to score");
    for (const Action a : {Action::Forward, Action::TurnLeft, Action::TurnRight}) {
      const int32_t token = builder.action_token(a);
      const auto n = std::count_if(val_set.begin(), val_set.end(),
                                   [&](const auto& s) { return s.labels[0] == token; });
      std::printf("held-out label %s: %.2f %%\n", action_name(a),
                  100.0 * double(n) / double(val_set.size()));
    }
    std::printf("%s labels: %zu train, %zu held-out\n", label.c_str(), train_set.size(),
                val_set.size());
    print_linear_reader(train_set, val_set, builder.candidate_tokens());

    for (const bool with_frames : {true, false}) {
      if (epochs == 0) break;  // the linear reader alone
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
