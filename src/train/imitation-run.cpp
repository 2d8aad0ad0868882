#include "train/imitation-run.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "common/atomic-file.h"
#include "common/splitmix64.h"
#include "eval/driver-agent.h"
#include "eval/episode-io.h"
#include "eval/evaluator.h"
#include "sim/shortest-path-follower.h"
#include "train/backbone-trainer.h"
#include "train/window-collection.h"
#include "train/window-sequences.h"

namespace edgevln::train {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct Progress {
  int round = 0;        // the round being trained
  int epochs_done = 0;  // of that round
  // The size of the data those epochs trained on (a resume must collect the same); -1: not
  // recorded (no epoch done yet, or a state.json from before this field).
  int64_t sequences = -1;
  // The trainer's optimizer step when this was written, the checkpoint's if it is not ahead;
  // -1: a state.json from before this field.
  int64_t step = -1;
};

Progress read_progress(const std::string& path) {
  Progress p;
  if (!fs::exists(path)) return p;
  try {
    const auto j = nlohmann::json::parse(read_file(path));
    p.round = j.at("round").get<int>();
    p.epochs_done = j.at("epochs_done").get<int>();
    if (j.contains("sequences")) p.sequences = j.at("sequences").get<int64_t>();
    if (j.contains("step")) p.step = j.at("step").get<int64_t>();
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": " + e.what() + " (expected {\"round\": N, \"epochs_done\": N})");
  }
  return p;
}

void write_progress(const std::string& path, const Progress& p) {
  nlohmann::json j{{"round", p.round}, {"epochs_done", p.epochs_done}};
  if (p.sequences >= 0) j["sequences"] = p.sequences;
  if (p.step >= 0) j["step"] = p.step;
  write_file_atomic(path, j.dump() + "\n");
}

// The curve as far as `p` got: a command killed after it wrote a line but before state.json
// moved on writes that line again when it resumes. Kept: earlier rounds, and of the resumed
// round its epochs done and, when one is done, its collection line.
void keep_curve_of(const std::string& path, const Progress& p) {
  if (!fs::exists(path)) return;
  const std::string text = read_file(path);
  std::string kept;
  for (size_t start = 0; start < text.size();) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    const std::string line = text.substr(start, end - start);
    start = end + 1;
    if (line.empty()) continue;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const nlohmann::json::exception& e) {
      throw Error(path + ": a line that is not JSON (" + e.what() + ")");
    }
    const int round = j.value("round", -1);
    const bool keep =
        round < p.round ||
        (round == p.round && j.contains("epoch") && j["epoch"].get<int>() <= p.epochs_done) ||
        (round == p.round && j.contains("collect") && p.epochs_done > 0);
    if (keep) kept += line + "\n";
  }
  if (kept != text) write_file_atomic(path, kept);
}

void append_curve(const std::string& path, const nlohmann::json& line) {
  const std::string text = fs::exists(path) ? read_file(path) : std::string();
  write_file_atomic(path, text + line.dump() + "\n");
}

// Each round rolls out its own slice of the train episodes, in a seeded order.
std::vector<eval::Episode> round_episodes(const std::vector<eval::Episode>& all, int round,
                                          const ImitationRunOptions& o) {
  const size_t first = round == 0 ? 0
                                  : static_cast<size_t>(o.expert_episodes) +
                                        static_cast<size_t>(round - 1) * o.on_policy_episodes;
  const int count = round == 0 ? o.expert_episodes : o.on_policy_episodes;
  std::vector<size_t> order(all.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  uint64_t state = o.seed ^ 0xD1B54A32D192ED03ull;
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[splitmix64(&state) % i]);
  std::vector<eval::Episode> chosen;
  for (int k = 0; k < count && !all.empty(); ++k)
    chosen.push_back(all[order[(first + static_cast<size_t>(k)) % all.size()]]);
  return chosen;
}

nlohmann::json collect_json(const CollectionStats& c) {
  return {{"episodes", c.episodes},
          {"success_rate", c.episodes ? static_cast<double>(c.successes) / c.episodes : 0.0},
          {"mean_steps", c.episodes ? static_cast<double>(c.steps) / c.episodes : 0.0},
          {"windows", c.windows},
          {"expert_takeovers", c.takeovers},
          {"noisy_steps", c.noisy_steps},
          {"labels", c.labels}};
}

double takeover_in_round(const ImitationRunOptions& o, int round) {
  if (round == 0 || o.expert_takeover.empty()) return 0.0;
  return o.expert_takeover[std::min<size_t>(static_cast<size_t>(round - 1),
                                            o.expert_takeover.size() - 1)];
}

std::string round_dir(const std::string& out, int round) {
  return (fs::path(out) / ("round-" + std::to_string(round))).string();
}

// recipe.json: one entry per command that started training, so a run grown over several
// commands (raising --rounds, resuming) records each with its options; an entry is written
// when training starts and completed when the command finishes. A file from before the list
// becomes its first entry.
nlohmann::json read_invocations(const std::string& path) {
  if (!fs::exists(path)) return nlohmann::json::array();
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(read_file(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": " + e.what() + " (expected the recipe this command writes)");
  }
  if (!j.is_object()) throw Error(path + ": expected a JSON object");
  if (!j.contains("invocations")) return nlohmann::json::array({j});
  if (!j["invocations"].is_array()) throw Error(path + ": \"invocations\" must be a list");
  return j["invocations"];
}

// `wall_s` < 0: the command has not finished.
nlohmann::json invocation_json(const ImitationRunOptions& o, const Progress& resumed_from,
                               double wall_s) {
  return {
      {"init", o.init_llm},
      {"vision", o.vision},
      {"train_projector", o.train_projector},
      {"train_tower_layers", o.train_tower_layers},
      {"episodes", o.episodes_path},
      {"val", o.val_path},
      {"val_count", o.val_count},
      {"expert_episodes", o.expert_episodes},
      {"on_policy_episodes", o.on_policy_episodes},
      {"rollout_steps", o.rollout_steps},
      {"rounds", o.rounds},
      {"epochs", o.epochs},
      {"on_policy_epochs", o.on_policy_epochs > 0 ? o.on_policy_epochs : o.epochs},
      {"expert_takeover", o.expert_takeover},
      {"expert_tolerance", o.expert_tolerance},
      {"expert_noise", o.expert_noise},
      {"keyframe_weight", o.keyframe_weight},
      {"free_space_poses", o.free_space_poses},
      {"free_space_metres", o.free_space_metres},
      {"lr", o.learning_rate},
      {"lr_schedule", o.cosine_decay ? "cosine" : "constant"},
      {"warmup_steps", o.warmup_steps},
      {"accumulate", o.accumulate},
      {"seed", o.seed},
      {"threads", o.threads},
      {"camera",
       {{"width", o.camera.width}, {"height", o.camera.height}, {"hfov_deg", o.camera.hfov_deg}}},
      {"resumed_from", {{"round", resumed_from.round}, {"epochs_done", resumed_from.epochs_done}}},
      {"finished", wall_s >= 0},
      {"wall_s", wall_s >= 0 ? nlohmann::json(wall_s) : nlohmann::json()}};
}

// Replaced whole, as every other file here: a reader never sees half a model.
void copy_file_atomic(const std::string& from, const std::string& to) {
  std::ifstream in(from, std::ios::binary);
  if (!in) throw Error(from + ": cannot open for reading");
  AtomicFile out(to);
  std::vector<char> buffer(1 << 20);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    out.write(buffer.data(), static_cast<size_t>(in.gcount()));
  }
  if (in.bad()) throw Error(from + ": read failed");
  out.commit();
}

// The vision file the model of `round` runs with: the round's own when the projector trains.
std::string round_vision(const ImitationRunOptions& o, int round) {
  return o.train_projector ? round_dir(o.out_dir, round) + "/vision.gguf" : o.vision;
}

// The trained pair: the last round's LLM and its vision file.
void copy_trained_pair(const ImitationRunOptions& o) {
  const std::string last = round_dir(o.out_dir, o.rounds - 1);
  copy_file_atomic(last + "/llm.gguf", (fs::path(o.out_dir) / "llm.gguf").string());
  copy_file_atomic(round_vision(o, o.rounds - 1), (fs::path(o.out_dir) / "vision.gguf").string());
}

// A rerun trains, or finishes, the run its directory holds: with the projector and tower
// layers trained or not, as the last command that trained it said (recipe.json; an entry from
// before a field: not trained).
void check_same_projector_training(const nlohmann::json& invocations, const ImitationRunOptions& o,
                                   const std::string& recipe_path) {
  if (invocations.empty()) return;
  const nlohmann::json& last = invocations.back();
  const bool trained = last.contains("train_projector") && last["train_projector"].is_boolean() &&
                       last["train_projector"].get<bool>();
  if (trained != o.train_projector)
    throw Error(recipe_path + ": the run in " + o.out_dir + " was trained " +
                (trained ? "with" : "without") + " --train-projector; rerun it " +
                (trained ? "with" : "without") + " the flag, or start another --out");
  const int layers =
      last.contains("train_tower_layers") && last["train_tower_layers"].is_number_integer()
          ? last["train_tower_layers"].get<int>()
          : 0;
  if (layers != o.train_tower_layers)
    throw Error(recipe_path + ": the run in " + o.out_dir +
                " was trained with --train-tower-layers " + std::to_string(layers) +
                "; rerun it with that, or start another --out");
}

void write_recipe(const std::string& path, const nlohmann::json& invocations) {
  write_file_atomic(path, nlohmann::json{{"invocations", invocations}}.dump(2) + "\n");
}

}  // namespace

int run_imitation(const ImitationRunOptions& o) {
  if (o.rounds < 1 || o.epochs < 1 || o.expert_episodes < 1 || o.on_policy_episodes < 1)
    throw Error(
        "train-backbone: --rounds, --epochs, --expert-episodes and --on-policy-episodes must be "
        ">= 1");
  if (o.accumulate < 1 || o.warmup_steps < 0)
    throw Error("train-backbone: --accumulate must be >= 1 and --warmup-steps >= 0");
  sim::check_tolerance_turns(o.expert_tolerance, "train-backbone: --expert-tolerance");
  if (o.train_tower_layers < 0 || (o.train_tower_layers > 0 && !o.train_projector))
    throw Error("train-backbone: --train-tower-layers " + std::to_string(o.train_tower_layers) +
                (o.train_tower_layers < 0 ? ", expected >= 0"
                                          : " needs --train-projector: the tower trains only "
                                            "with the projector"));
  for (size_t i = 0; i < o.expert_takeover.size(); ++i)
    if (!(o.expert_takeover[i] >= 0.0 && o.expert_takeover[i] <= 1.0))
      throw Error("train-backbone: --expert-takeover value " + std::to_string(i + 1) + " (round " +
                  std::to_string(i + 1) + ") is " + std::to_string(o.expert_takeover[i]) +
                  ", expected a probability in 0..1");
  if (!(o.expert_noise >= 0.0 && o.expert_noise < 1.0))
    throw Error("train-backbone: --expert-noise " + std::to_string(o.expert_noise) +
                ", expected a probability 0 <= p < 1 (at 1 the expert never stops)");
  if (o.free_space_poses < 0)
    throw Error("train-backbone: --free-space-poses " + std::to_string(o.free_space_poses) +
                ", expected >= 0");
  if (!(o.free_space_metres > 0))
    throw Error("train-backbone: --free-space-metres " + std::to_string(o.free_space_metres) +
                ", expected > 0");
  const auto start = Clock::now();
  make_directories(o.out_dir);
  const std::string state_path = (fs::path(o.out_dir) / "state.json").string();
  const std::string checkpoint_path = (fs::path(o.out_dir) / "checkpoint.gguf").string();
  const std::string curve_path = (fs::path(o.out_dir) / "curve.jsonl").string();
  Progress resume = read_progress(state_path);
  const std::string recipe_path = (fs::path(o.out_dir) / "recipe.json").string();
  nlohmann::json invocations = read_invocations(recipe_path);  // a bad file fails here
  check_same_projector_training(invocations, o, recipe_path);

  if (resume.round >= o.rounds) {  // finished: nothing to train, the recipe stays as it is
    copy_trained_pair(o);
    return 0;
  }

  RuntimeOptions runtime;
  runtime.threads = o.threads;
  auto vision = VisionEncoder::load(o.vision, runtime);
  auto init_llm = LanguageModel::load(o.init_llm, LanguageModel::Options{}, runtime);
  const std::string mismatch =
      model::backbone_pair_mismatch(o.init_llm, static_cast<uint32_t>(init_llm->embedding_dim()),
                                    o.vision, static_cast<uint32_t>(vision->embedding_dim()));
  if (!mismatch.empty()) throw Error(mismatch);
  const DriverOptions driver_options = reference_driver_options();
  if (o.train_tower_layers > vision->feature_layer())
    throw Error("train-backbone: --train-tower-layers " + std::to_string(o.train_tower_layers) +
                ", expected 0.." + std::to_string(vision->feature_layer()) + " (the tower layers " +
                o.vision + " runs)");
  // With the vision side trained, each frame's hidden state entering the first trained layer.
  const WindowSequenceBuilder builder(
      *init_llm, driver_options, vision->tokens_per_frame(),
      o.train_projector ? vision->feature_layer() - o.train_tower_layers : -1);

  TrainerOptions topt;
  topt.optimizer.learning_rate = o.learning_rate;
  topt.optimizer.clip_norm = 1.0f;
  topt.accumulation = o.accumulate;
  topt.seed = o.seed;
  topt.threads = o.threads;
  topt.candidates = builder.candidate_tokens();
  topt.keyframe_weight = o.keyframe_weight;
  if (o.train_projector) topt.projector_vision = o.vision;
  topt.tower_layers = o.train_tower_layers;
  auto trainer = BackboneTrainer::create(o.init_llm, topt);
  // An epoch saves its checkpoint, then state.json: a command killed between the two left a
  // checkpoint one epoch ahead (with no state.json at all after the first epoch).
  const bool have_state = fs::exists(state_path);
  if (resume.round > 0 || resume.epochs_done > 0 || (!have_state && fs::exists(checkpoint_path))) {
    trainer->load_checkpoint(checkpoint_path);
    const int64_t recorded = have_state ? resume.step : 0;
    if (recorded >= 0 && trainer->step() != recorded) {
      if (trainer->step() < recorded)
        throw Error(checkpoint_path + ": optimizer step " + std::to_string(trainer->step()) +
                    ", expected " + std::to_string(recorded) + " as " + state_path +
                    " records (a checkpoint older than the run's state)");
      ++resume.epochs_done;
      resume.step = trainer->step();
    }
  }
  keep_curve_of(curve_path, resume);

  eval::EvalOptions rollout;
  rollout.camera = o.camera;
  rollout.progress = false;
  rollout.agent_name = "train";
  const auto train_set = eval::read_episodes(o.episodes_path).episodes;

  ExpertOptions expert;
  expert.follower.tolerance_turns = o.expert_tolerance;
  // Held-out expert windows: the loss curve's validation column.
  std::vector<TrainingSequence> held_out;
  if (!o.val_path.empty()) {
    auto val = eval::read_episodes(o.val_path).episodes;
    val.resize(std::min<size_t>(val.size(), 50));
    collect_windows(val, *vision, nullptr, expert, builder, rollout, "held-out expert windows",
                    o.progress, &held_out);
  }

  invocations.push_back(invocation_json(o, resume, -1));
  write_recipe(recipe_path, invocations);
  std::vector<TrainingSequence> data;
  for (int round = 0; round < o.rounds; ++round) {
    const auto episodes = round_episodes(train_set, round, o);
    // Rounds before the resumed one are collected again: collection is deterministic.
    std::unique_ptr<VisionEncoder> student_vision;
    std::unique_ptr<LanguageModel> student_llm;
    std::unique_ptr<Driver> student;
    if (round > 0) {
      if (o.train_projector)
        student_vision = VisionEncoder::load(round_vision(o, round - 1), runtime);
      student_llm = LanguageModel::load(round_dir(o.out_dir, round - 1) + "/llm.gguf",
                                        LanguageModel::Options{}, runtime);
      student =
          Driver::create(student_vision ? *student_vision : *vision, *student_llm, driver_options);
    }
    eval::EvalOptions round_rollout = rollout;
    if (round > 0) round_rollout.max_steps = o.rollout_steps;  // the expert ends by itself
    ExpertOptions round_expert = expert;
    round_expert.noise = o.expert_noise;
    round_expert.seed = o.seed + static_cast<uint64_t>(round);
    round_expert.takeover = takeover_in_round(o, round);
    const auto collected = collect_windows(
        episodes, student_vision ? *student_vision : *vision, student.get(), round_expert, builder,
        round_rollout, "round " + std::to_string(round) + (round ? " on-policy" : " expert"),
        o.progress, &data);
    size_t free_space_frames = 0;
    if (round == 0 && o.free_space_poses > 0) {
      FreeSpaceOptions free_space;
      free_space.poses_per_episode = o.free_space_poses;
      free_space.free_ahead_m = o.free_space_metres;
      free_space.seed = o.seed;
      auto frames =
          free_space_sequences(episodes, *vision, builder, o.camera, free_space, o.progress);
      free_space_frames = frames.size();
      data.insert(data.end(), std::make_move_iterator(frames.begin()),
                  std::make_move_iterator(frames.end()));
    }
    if (round < resume.round) continue;
    if (round == resume.round && resume.sequences >= 0 &&
        static_cast<int64_t>(data.size()) != resume.sequences)
      throw Error(state_path + ": round " + std::to_string(round) + " was trained on " +
                  std::to_string(resume.sequences) + " sequences, this command collects " +
                  std::to_string(data.size()) +
                  " (resume with the same --expert-episodes, --on-policy-episodes, "
                  "--rollout-steps, --expert-takeover, --expert-noise, --expert-tolerance, "
                  "--free-space-poses, --free-space-metres and --seed)");
    if (round > resume.round || resume.epochs_done == 0) {
      auto collect = collect_json(collected);
      if (round == 0) collect["free_space_frames"] = free_space_frames;
      append_curve(curve_path, {{"round", round}, {"collect", collect}});
    }

    const int epochs = round > 0 && o.on_policy_epochs > 0 ? o.on_policy_epochs : o.epochs;
    const int first_epoch = round == resume.round ? resume.epochs_done : 0;
    const auto steps_per_epoch = static_cast<int64_t>(
        (data.size() + static_cast<size_t>(o.accumulate) - 1) / static_cast<size_t>(o.accumulate));
    LearningRateSchedule schedule;
    schedule.shape = o.cosine_decay ? LearningRateSchedule::Shape::Cosine
                                    : LearningRateSchedule::Shape::Constant;
    schedule.first_step = trainer->step() - first_epoch * steps_per_epoch;
    schedule.steps = epochs * steps_per_epoch;
    schedule.warmup_steps = o.warmup_steps;
    trainer->set_schedule(schedule);
    for (int epoch = first_epoch; epoch < epochs; ++epoch) {
      const auto stats = trainer->train_epoch(data, [&](const TrainProgress& p) {
        if (o.progress && (p.done % 50 == 0 || p.done == p.total))
          std::fprintf(stderr, "\rround %d epoch %d: %d/%d sequences, loss %.4f", round, epoch + 1,
                       p.done, p.total, p.mean_loss);
      });
      if (o.progress) std::fprintf(stderr, "\n");
      nlohmann::json line{{"round", round},
                          {"epoch", epoch + 1},
                          {"train_loss", stats.mean_loss},
                          {"train_accuracy", stats.accuracy},
                          {"sequences", data.size()},
                          {"wall_s", std::chrono::duration<double>(Clock::now() - start).count()}};
      if (!held_out.empty()) {
        const auto v = trainer->evaluate(held_out);
        line["val_loss"] = v.mean_loss;
        line["val_accuracy"] = v.accuracy;
        line["val_keyframe_accuracy"] = v.keyframe_accuracy;
      }
      // The line before the checkpoint: a resume keeps it when the checkpoint landed and
      // drops it when not (keep_curve_of), so the curve never misses an epoch.
      append_curve(curve_path, line);
      trainer->save_checkpoint(checkpoint_path);
      write_progress(state_path,
                     {round, epoch + 1, static_cast<int64_t>(data.size()), trainer->step()});
    }

    const std::string dir = round_dir(o.out_dir, round);
    make_directories(dir);
    // The trained model at full precision (F16 table); the shipped file is quantized from it.
    ExportOptions export_options;
    export_options.embedding_type = GGML_TYPE_F16;
    export_options.weight_type = GGML_TYPE_F32;
    export_options.decoding = driver_options;  // what the window sequences were built with
    trainer->export_gguf(dir + "/llm.gguf", export_options);
    if (o.train_projector) trainer->export_vision_gguf(round_vision(o, round));
    if (!o.val_path.empty()) {
      auto llm = LanguageModel::load(dir + "/llm.gguf", LanguageModel::Options{}, runtime);
      auto round_encoder = VisionEncoder::load(round_vision(o, round), runtime);
      auto driver = Driver::create(*round_encoder, *llm, driver_options);
      eval::EvalOptions val = rollout;
      val.episodes_path = o.val_path;
      val.limit = o.val_count;
      val.out_dir = dir + "/val";
      val.agent_name = "driver";
      val.progress = o.progress;
      const auto s = eval::run_eval(val, eval::driver_agent_factory(*driver));
      append_curve(curve_path, {{"round", round},
                                {"val_closed_loop",
                                 {{"episodes", s.episodes},
                                  {"sr", s.success},
                                  {"osr", s.oracle_success},
                                  {"spl", s.spl},
                                  {"ne", s.ne}}}});
    }
    write_progress(state_path, {round + 1, 0, -1, trainer->step()});
  }

  copy_trained_pair(o);
  invocations.back() =
      invocation_json(o, resume, std::chrono::duration<double>(Clock::now() - start).count());
  write_recipe(recipe_path, invocations);
  return 0;
}

}  // namespace edgevln::train
