#include <edgevln/edgevln.h>

#include "model/backbone-format.h"
#include "model/gguf-file.h"

namespace edgevln {

DriverOptions trained_driver_options(const std::string& llm_path, DriverOptions base) {
  const model::TrainedDecoding trained = model::read_trained_decoding(model::GgufFile(llm_path));
  base.constrain_to_actions = trained.constrain_to_actions.value_or(base.constrain_to_actions);
  base.min_chunk_actions = trained.min_chunk_actions.value_or(base.min_chunk_actions);
  base.max_chunk_actions = trained.max_chunk_actions.value_or(base.max_chunk_actions);
  return base;
}

}  // namespace edgevln
