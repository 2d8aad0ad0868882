// What a stop head is: its kind, the inputs it reads and their widths, its layer widths, its
// loss, its trigger and where it came from; and the parameter tensors that shape implies, in
// the one order the file, the inference code and the trainer all use.
#pragma once

#include <edgevln/edgevln.h>

#include <cstdint>
#include <string>
#include <vector>

namespace edgevln::stop {

// The paper's seven candidates are five architectures: the two vision MLPs differ by loss
// only, the two hidden-state MLPs by tap layer.
enum class HeadKind { MlpVision, MlpConcat, MlpFilm, MlpHidden, Latte };
const char* kind_name(
    HeadKind kind);  // "mlp-vision", "mlp-concat", "mlp-film", "mlp-hidden", "latte"
// Throws naming `where` for an unknown name.
HeadKind parse_kind(const std::string& name, const std::string& where);
inline constexpr const char* kKindNames = "mlp-vision | mlp-concat | mlp-film | mlp-hidden | latte";

enum class Loss { Mse, AsymmetricMse };
const char* loss_name(Loss loss);  // "mse", "asymmetric-mse"
Loss parse_loss(const std::string& name, const std::string& where);

// LATTE's transformer (paper: d = 256, 2 pre-norm layers, 4 heads, FFN 512, a buffer of 256
// decisions, a causal moving average over 16).
struct LatteShape {
  int width = 256;
  int layers = 2;
  int heads = 4;
  int ffn = 512;
  int buffer = 256;  // decisions attended to (and learned positions)
  int average = 16;  // decisions in the moving average of the input
};

struct HeadConfig {
  HeadKind kind = HeadKind::Latte;
  int tap_layer = -1;         // mlp-hidden and latte: the HF hidden_states index read
  int hidden_width = 0;       // LLM width, where the hidden state is read
  int vision_width = 0;       // tower width, where vision features are read
  int instruction_width = 0;  // LLM width, where the instruction is read
  std::vector<int> mlp_widths = {1024, 256};  // the MLP kinds' hidden layers
  LatteShape latte;
  float layer_norm_eps = 1e-5f;  // PyTorch's nn.LayerNorm default
  Loss loss = Loss::Mse;
  float asymmetry = 4.0f;  // asymmetric MSE: weight of a rank above its target
  StopTrigger trigger;
  std::string trigger_tuning = "untuned";  // how the trigger was chosen (stop-head tune)
  // Provenance: the backbone whose features trained the head, and how it was trained (JSON).
  std::string backbone_llm, backbone_llm_sha256, backbone_vision, backbone_vision_sha256;
  std::string training = "{}";

  bool reads_hidden() const { return kind == HeadKind::MlpHidden || kind == HeadKind::Latte; }
  bool reads_vision() const {
    return kind == HeadKind::MlpVision || kind == HeadKind::MlpConcat || kind == HeadKind::MlpFilm;
  }
  bool reads_instruction() const {
    return kind == HeadKind::MlpConcat || kind == HeadKind::MlpFilm;
  }
  // Width of the vector the first trainable layer reads (the FiLM MLP reads the modulated
  // vision features).
  int input_width() const;
};

// A head of `kind` for a backbone of these widths, with the paper's layer sizes.
HeadConfig default_head_config(HeadKind kind, int llm_width, int tower_width, int tap_layer);
// Throws naming `where` and the field for any value the code cannot run.
void validate_head_config(const HeadConfig& config, const std::string& where);

// Throws "where: edgevln.stop_head.<field>: found X, expected Y" when the head cannot read a
// backbone of these widths (the tap layer must be one of the LLM's 1..layers-1).
void check_head_fits(const HeadConfig& config, const std::string& where, int llm_width,
                     int llm_layers, int tower_width);
void check_head_fits(const StopHead& head, const std::string& where, int llm_width, int llm_layers,
                     int tower_width);

// The input feature groups a head normalises, each with a mean and a scale (1 / std) tensor.
enum class InputGroup { Hidden, Vision, Instruction };
std::vector<InputGroup> input_groups(const HeadConfig& config);
const char* group_name(InputGroup group);  // "hidden", "vision", "instruction"
int group_width(const HeadConfig& config, InputGroup group);

struct ParameterSpec {
  std::string name;
  std::vector<int64_t> shape;  // ggml order: shape[0] is contiguous (a matrix's input side)
  enum class Init { Matrix, Zeros, Ones, Position } init = Init::Zeros;
  bool trainable = true;  // false: the input statistics, set from the training data
  int64_t elements() const;
};
// Every tensor of the head in file order.
std::vector<ParameterSpec> head_parameters(const HeadConfig& config);
int64_t trainable_parameter_count(const HeadConfig& config);

}  // namespace edgevln::stop
