// StopHead::load: a head file behind the public interface.
#include <edgevln/edgevln.h>

#include <algorithm>

#include "stop/head-network.h"

namespace edgevln {

namespace {

class FileStopHead final : public StopHead {
 public:
  explicit FileStopHead(const std::string& path)
      : path_(path), network_(stop::read_head_file(path), path) {}

  const std::string& path() const override { return path_; }
  std::string kind() const override { return stop::kind_name(config().kind); }
  int tap_layer() const override { return config().tap_layer; }
  int hidden_width() const override { return config().hidden_width; }
  int vision_width() const override { return config().vision_width; }
  int instruction_width() const override { return config().instruction_width; }
  const StopTrigger& trigger() const override { return config().trigger; }

  void check_backbone(const VisionEncoder& vision, const LanguageModel& llm) const override {
    const stop::HeadConfig& c = config();
    const auto mismatch = [&](const char* field, int found, const std::string& expected) {
      throw Error(path_ + ": edgevln.stop_head." + field + ": found " + std::to_string(found) +
                  ", expected " + expected);
    };
    if (c.reads_hidden()) {
      if (c.hidden_width != llm.embedding_dim())
        mismatch("hidden_width", c.hidden_width,
                 std::to_string(llm.embedding_dim()) + " (the LLM's embedding_length)");
      if (c.tap_layer > llm.layer_count() - 1)
        mismatch("tap_layer", c.tap_layer,
                 "1.." + std::to_string(llm.layer_count() - 1) + " (the LLM has " +
                     std::to_string(llm.layer_count()) + " layers)");
      const auto& taps = llm.tap_layers();
      if (std::find(taps.begin(), taps.end(), c.tap_layer) == taps.end())
        mismatch("tap_layer", c.tap_layer,
                 "one of the layers the LLM taps (load it with tap layer " +
                     std::to_string(c.tap_layer) + ")");
    }
    if (c.reads_vision() && c.vision_width != vision.tower_width())
      mismatch("vision_width", c.vision_width,
               std::to_string(vision.tower_width()) + " (the vision tower's embedding_length)");
    if (c.reads_instruction() && c.instruction_width != llm.embedding_dim())
      mismatch("instruction_width", c.instruction_width,
               std::to_string(llm.embedding_dim()) + " (the LLM's embedding_length)");
  }

  std::unique_ptr<Episode> begin_episode() const override { return network_.begin_episode(); }

 private:
  const stop::HeadConfig& config() const { return network_.config(); }

  std::string path_;
  stop::HeadNetwork network_;
};

}  // namespace

std::unique_ptr<StopHead> StopHead::load(const std::string& path) {
  return std::make_unique<FileStopHead>(path);
}

}  // namespace edgevln
