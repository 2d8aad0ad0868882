// Whitening the projector's output. The raw tokens of a tower vary mostly along a few
// directions (with the structured tower: a region's mean colour), and a learner that does not
// whiten its inputs (the LLM under Adam) picks up the smaller variations, where a wall meets
// the floor, far more slowly. Fitted on the token rows of sample frames, the whitening is an
// affine map x' = A (x - mean) with A = s U diag(1 / sqrt(lambda)) U^T over the directions the
// rows vary in (ZCA: the closest whitening to the raw tokens) and 0 elsewhere. It is folded
// into the last projector layer (mm.2), so the file keeps its architecture and any runtime
// that reads it, and pooling, which averages tokens, commutes with it.
#pragma once

#include <string>
#include <vector>

namespace edgevln::vision {

struct ProjectorWhitening {
  int dim = 0;
  std::vector<double> matrix;  // dim x dim, row-major: x' = matrix * x + offset
  std::vector<double> offset;  // dim
  int directions = 0;          // directions whose variance was kept (the rest map to 0)
  double scale = 0;            // the spread s of every kept direction
};

// Fits the whitening on `rows` (count x dim floats, row-major). Every kept direction gets the
// spread that gives the whitened rows a mean square of target_rms^2 per coordinate; directions
// with variance below min_relative_variance x the largest are dropped. Throws Error when there
// are fewer than two rows, `rows` is not a whole number of rows, or min_relative_variance is not
// in [0, 1). The eigendecomposition (cyclic Jacobi) costs O(dim^3) per sweep: made for the tiny
// preset's 256 (the fit takes seconds), not for the 8B's 3584.
ProjectorWhitening fit_projector_whitening(const std::vector<float>& rows, int dim,
                                           double target_rms, double min_relative_variance = 1e-6);

// x' for each row of `rows`.
std::vector<float> apply_projector_whitening(const ProjectorWhitening& whitening,
                                             const std::vector<float>& rows);

// Copies the vision GGUF at `in_path` to `out_path` with mm.2 (weight and bias) replaced by
// the whitening of its output, in F32: the gains of weakly varying directions would amplify a
// half type's rounding. Every other tensor and key is kept, except `edgevln.synth.recipe`
// (`synth` must not take the file for its own), and `edgevln.vision.whitening` records the
// fit. Throws Error naming the file when the whitening does not match its projection size.
void write_whitened_vision(const std::string& in_path, const ProjectorWhitening& whitening,
                           const std::string& out_path, const std::string& description);

}  // namespace edgevln::vision
