#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>

#include "eval/episode-generator.h"
#include "eval/episode-io.h"
#include "eval/evaluator.h"
#include "eval/gzip-file.h"

namespace edgevln::eval {
namespace {

std::string scratch(const std::string& name) {
  const char* t = std::getenv("EDGEVLN_TEST_TMP");
  const std::string dir = std::string(t ? t : "/tmp") + "/eval-io";
  make_directories(dir);
  return dir + "/" + name;
}

TEST(EpisodeIo, RoundTripGzip) {
  EpisodeSet set;
  Episode e;
  e.episode_id = 17;
  e.trajectory_id = 4;
  e.scene_id = "edgevln/house_0001";
  e.start_position = {1.5, 0, -2.25};
  e.start_rotation = {0, 0.5, 0, 0.8660254037844386};
  e.goal_position = {3, 0, 4};
  e.instruction_text = "Walk past the sofa and stop.";
  e.reference_path = {{1.5, 0, -2.25}, {3, 0, 4}};
  e.geodesic_distance = 7.25;
  set.vocab = build_vocab({e.instruction_text});
  e.instruction_tokens = encode_tokens(e.instruction_text, set.vocab);
  set.episodes.push_back(e);
  const std::string path = scratch("rt.json.gz");
  write_episodes(path, set);
  const EpisodeSet back = read_episodes(path);
  ASSERT_EQ(back.episodes.size(), 1u);
  const Episode& b = back.episodes[0];
  EXPECT_EQ(b.episode_id, 17);
  EXPECT_EQ(b.trajectory_id, 4);
  EXPECT_EQ(b.scene_id, e.scene_id);
  EXPECT_EQ(b.start_position, e.start_position);
  EXPECT_EQ(b.start_rotation, e.start_rotation);
  EXPECT_EQ(b.goal_position, e.goal_position);
  EXPECT_EQ(b.instruction_text, e.instruction_text);
  EXPECT_EQ(b.instruction_tokens, e.instruction_tokens);
  EXPECT_EQ(b.instruction_tokens.size(), 200u);
  EXPECT_EQ(b.reference_path, e.reference_path);
  EXPECT_EQ(b.geodesic_distance, 7.25);
  EXPECT_EQ(back.vocab, set.vocab);

  GroundTruthMap gt;
  gt[17] = {{1, 1, 2, 0}, 2, {{1.5, 0, -2.25}, {1.5, 0, -2.5}, {1.5, 0, -2.75}, {1.5, 0, -2.75}}};
  write_ground_truth(scratch("rt_gt.json.gz"), gt);
  EXPECT_EQ(ground_truth_path_for(path), scratch("rt_gt.json.gz"));
  const GroundTruthMap gb = read_ground_truth(scratch("rt_gt.json.gz"));
  ASSERT_EQ(gb.count(17), 1u);
  EXPECT_EQ(gb.at(17).actions, gt[17].actions);
  EXPECT_EQ(gb.at(17).forward_steps, 2);
  EXPECT_EQ(gb.at(17).locations, gt[17].locations);
}

// The shape of an R2R-CE file (fields as in VLN-CE's val_unseen.json.gz), plain JSON.
const char* kRealShaped =
    R"({"episodes": [{"episode_id": 1, "trajectory_id": 4, "scene_id": "mp3d/zsNo4HB9uLZ/zsNo4HB9uLZ.glb",
  "start_position": [-1.8, 0.17, 2.4], "start_rotation": [0, 0.97, 0, -0.22], "info": {"geodesic_distance": 9.89},
  "goals": [{"position": [3.1, 0.17, -4.4], "radius": 3.0}],
  "instruction": {"instruction_text": "Walk out of the bathroom and turn left.", "instruction_tokens": [2384, 1560, 1, 0, 0]},
  "reference_path": [[-1.8, 0.17, 2.4], [0.5, 0.17, -1.0], [3.1, 0.17, -4.4]]}],
  "instruction_vocab": {"word_list": ["<PAD>", "<UNK>", "walk"], "word2idx_dict": {"<PAD>": 0}, "itos": [], "stoi": {},
  "num_vocab": 3, "UNK_INDEX": 1, "PAD_INDEX": 0}})";

TEST(EpisodeIo, ReadsRealVlnCeShape) {
  const std::string path = scratch("real.json");
  std::ofstream(path) << kRealShaped;
  const EpisodeSet set = read_episodes(path);
  ASSERT_EQ(set.episodes.size(), 1u);
  EXPECT_EQ(set.episodes[0].scene_id, "mp3d/zsNo4HB9uLZ/zsNo4HB9uLZ.glb");
  EXPECT_NEAR(set.episodes[0].geodesic_distance, 9.89, 1e-12);
  EXPECT_EQ(set.episodes[0].reference_path.size(), 3u);
  EXPECT_EQ(set.vocab.size(), 3u);
  // Evaluating it reports the scene clearly instead of failing somewhere inside.
  EvalOptions o;
  o.episodes_path = path;
  o.out_dir = scratch("real-run");
  o.progress = false;
  try {
    run_eval(o, baseline_agent_factory("expert", 0));
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("zsNo4HB9uLZ"), std::string::npos) << m;
    EXPECT_NE(m.find("cannot render"), std::string::npos) << m;
  }
}

TEST(EpisodeIo, ErrorsNameTheField) {
  const std::string path = scratch("bad.json");
  std::ofstream(path)
      << R"({"episodes": [{"episode_id": 3, "scene_id": "x", "start_position": [1, 2]}]})";
  try {
    read_episodes(path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("episodes[0].start_position"), std::string::npos)
        << e.what();
  }
}

TEST(EpisodeIo, ValuesTheEvaluatorCannotHonourAreRefused) {
  const nlohmann::json real = nlohmann::json::parse(kRealShaped);
  const auto refusal = [&](const std::string& name,
                           const std::function<void(nlohmann::json&)>& edit) {
    nlohmann::json j = real;
    edit(j);
    const std::string path = scratch(name + ".json");
    std::ofstream(path) << j.dump();
    try {
      read_episodes(path);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const auto second = [](nlohmann::json& j) {
    j["episodes"].push_back(j["episodes"][0]);
    return std::ref(j["episodes"][1]);
  };
  EXPECT_NE(refusal("duplicate", [&](nlohmann::json& j) { second(j); })
                .find("episodes[1].episode_id: 1 is also episodes[0]'s; expected each id once"),
            std::string::npos);
  EXPECT_EQ(refusal("distinct", [&](nlohmann::json& j) { second(j).get()["episode_id"] = 2; }),
            "accepted");
  EXPECT_NE(refusal("negative-geodesic",
                    [](nlohmann::json& j) { j["episodes"][0]["info"]["geodesic_distance"] = -3; })
                .find("info.geodesic_distance: expected a value >= 0, found -3"),
            std::string::npos);
  EXPECT_NE(refusal("negative-radius",
                    [](nlohmann::json& j) { j["episodes"][0]["goals"][0]["radius"] = -1; })
                .find("goals[0].radius: expected a value >= 0"),
            std::string::npos);
  EXPECT_NE(refusal("empty-path",
                    [](nlohmann::json& j) {
                      j["episodes"][0]["reference_path"] = nlohmann::json::array();
                    })
                .find("reference_path: expected a non-empty array of points"),
            std::string::npos);
  // JSON has no NaN or infinity; a number beyond a double is a parse error naming the file.
  const std::string path = scratch("infinite.json");
  std::string text = real.dump();
  text.replace(text.find("9.89"), 4, "1e999");
  std::ofstream(path) << text;
  try {
    read_episodes(path);
    ADD_FAILURE() << "an overflowing geodesic distance was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": not valid JSON"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("number overflow"), std::string::npos) << e.what();
  }
}

TEST(EpisodeIo, AStartOutsideTheHouseStopsTheRunNamingTheEpisode) {
  EpisodesOptions g;
  g.split = "val_unseen";
  g.count = 2;
  g.seed = 1;
  g.out_path = scratch("outside.json.gz");
  g.progress = false;
  write_episode_files(g);
  EpisodeSet set = read_episodes(g.out_path);
  set.episodes[1].start_position = {400.0, set.episodes[1].start_position[1], -400.0};
  write_episodes(g.out_path, set);
  EvalOptions o;
  o.episodes_path = g.out_path;
  o.out_dir = scratch("outside-run");
  o.progress = false;
  try {
    run_eval(o, baseline_agent_factory("forward", 0));
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("episode " + std::to_string(set.episodes[1].episode_id)), std::string::npos)
        << m;
    EXPECT_NE(m.find("no path from start_position [400.000"), std::string::npos) << m;
  }
  // The episode before it keeps its result, so a corrected file's rerun resumes.
  EXPECT_EQ(read_results_file(o.out_dir + "/results.jsonl", false).size(), 1u);
}

}  // namespace
}  // namespace edgevln::eval
