// StopHead::load: a head file behind the public interface.
#include <edgevln/edgevln.h>

#include <algorithm>

#include "stop/head-network.h"

namespace edgevln::stop {

namespace {

class FileStopHead final : public StopHead {
 public:
  explicit FileStopHead(const std::string& path)
      : path_(path), network_(read_head_file(path), path) {}

  const std::string& path() const override { return path_; }
  std::string kind() const override { return kind_name(config().kind); }
  int tap_layer() const override { return config().tap_layer; }
  int hidden_width() const override { return config().hidden_width; }
  int vision_width() const override { return config().vision_width; }
  int instruction_width() const override { return config().instruction_width; }
  const StopTrigger& trigger() const override { return config().trigger; }

  void check_backbone(const VisionEncoder& vision, const LanguageModel& llm) const override {
    const HeadConfig& c = config();
    check_head_fits(*this, path_, llm.embedding_dim(), llm.layer_count(), vision.tower_width());
    const auto& taps = llm.tap_layers();
    if (c.reads_hidden() && std::find(taps.begin(), taps.end(), c.tap_layer) == taps.end())
      throw Error(path_ + ": edgevln.stop_head.tap_layer: found " + std::to_string(c.tap_layer) +
                  ", expected one of the layers the LLM taps (load it with tap layer " +
                  std::to_string(c.tap_layer) + ")");
  }

  std::unique_ptr<Episode> begin_episode() const override { return network_.begin_episode(); }

 private:
  const HeadConfig& config() const { return network_.config(); }

  std::string path_;
  HeadNetwork network_;
};

}  // namespace

}  // namespace edgevln::stop

namespace edgevln {

std::unique_ptr<StopHead> StopHead::load(const std::string& path) {
  return std::make_unique<stop::FileStopHead>(path);
}

}  // namespace edgevln
