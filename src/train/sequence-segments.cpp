#include "train/sequence-segments.h"

namespace edgevln::train {

std::vector<Segment> to_segments(const TrainingSequence& sequence, int n_embd, bool tap_images) {
  std::vector<Segment> segments;
  const auto row = static_cast<size_t>(n_embd);
  size_t image_row = 0;
  for (size_t i = 0; i < sequence.tokens.size();) {
    size_t end = i;
    const bool image = sequence.tokens[i] == -1;
    while (end < sequence.tokens.size() && (sequence.tokens[end] == -1) == image) ++end;
    if (image) {
      const auto first = sequence.image_rows.begin() + static_cast<std::ptrdiff_t>(image_row * row);
      const auto last = first + static_cast<std::ptrdiff_t>((end - i) * row);
      segments.push_back(Segment::from_embeddings({first, last}, tap_images));
      image_row += end - i;
    } else {
      segments.push_back(
          Segment::from_tokens({sequence.tokens.begin() + static_cast<std::ptrdiff_t>(i),
                                sequence.tokens.begin() + static_cast<std::ptrdiff_t>(end)}));
    }
    i = end;
  }
  return segments;
}

}  // namespace edgevln::train
