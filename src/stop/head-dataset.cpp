#include "stop/head-dataset.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "common/splitmix64.h"
#include "stop/goal-label.h"
#include "stop/head-graph.h"
#include "stop/head-inputs.h"

namespace edgevln::stop {

namespace {

size_t parameter_index(const HeadConfig& config, const std::string& name) {
  const auto specs = head_parameters(config);
  for (size_t i = 0; i < specs.size(); ++i)
    if (specs[i].name == name) return i;
  throw Error("stop head: no parameter '" + name + "'");
}

std::string norm_name(InputGroup group, const char* what) {
  return std::string("norm.") + group_name(group) + "." + what;
}

void require_finite(const float* row, int width, const std::string& where, int64_t episode,
                    size_t decision, const char* what) {
  for (int i = 0; i < width; ++i)
    if (!std::isfinite(row[i]))
      throw Error(where + ": episode " + std::to_string(episode) + ", decision " +
                  std::to_string(decision) + ": " + what + " feature " + std::to_string(i) +
                  " is not finite");
}

// The standardised rows of one decision written into the batch's graph inputs at `row`.
void put_row(const HeadConfig& c, const HeadWeights& w, const HeadEpisode& e, int k, int row,
             HeadBatch& b) {
  const auto groups = input_groups(c);
  const auto widths = graph_input_widths(c);
  int column = 0;
  for (size_t g = 0; g < groups.size(); ++g) {
    const int width = group_width(c, groups[g]);
    const size_t input = c.kind == HeadKind::MlpConcat ? 0 : g;
    float* out = b.inputs[input].data() + static_cast<size_t>(row) * widths[input] +
                 (c.kind == HeadKind::MlpConcat ? column : 0);
    normalise(e.groups[g].data() + static_cast<size_t>(k) * width,
              w.at(parameter_index(c, norm_name(groups[g], "mean"))).data(),
              w.at(parameter_index(c, norm_name(groups[g], "scale"))).data(), width, out);
    column += width;
  }
  b.targets[static_cast<size_t>(row)] = e.targets[static_cast<size_t>(k)];
}

HeadBatch empty_batch(const HeadConfig& c, int rows) {
  HeadBatch b;
  b.rows = rows;
  for (int width : graph_input_widths(c))
    b.inputs.emplace_back(static_cast<size_t>(rows) * width, 0.0f);
  b.targets.assign(static_cast<size_t>(rows), 0.0f);
  b.row_weights.assign(static_cast<size_t>(rows), 0.0f);
  return b;
}

}  // namespace

std::vector<HeadEpisode> head_episodes(const Collection& col, const HeadConfig& c,
                                       const std::string& rollouts) {
  if (rollouts != "successful" && rollouts != "all")
    throw Error("--rollouts: found '" + rollouts + "', expected successful | all");
  const CollectionMeta& m = col.meta();
  check_head_fits(c, "a head for " + col.where(), m.llm_width, m.llm_layers, m.tower_width);
  const int hidden_at = c.reads_hidden() ? col.hidden_offset(c.tap_layer) : 0;
  const auto groups = input_groups(c);
  std::vector<HeadEpisode> out;
  for (size_t i = 0; i < col.episodes().size(); ++i) {
    const CollectedEpisode& ce = col.episodes()[i];
    if (rollouts == "successful" && !ce.result.success) continue;
    if (ce.decisions() == 0) continue;
    HeadEpisode e;
    e.episode_id = ce.episode_id;
    e.success = ce.result.success;
    e.decisions = static_cast<int>(ce.decisions());
    e.targets = episode_targets(ce);
    for (InputGroup g : groups) {
      const int width = group_width(c, g);
      std::vector<float> rows(ce.decisions() * static_cast<size_t>(width));
      for (size_t k = 0; k < ce.decisions(); ++k) {
        float* out_row = rows.data() + k * width;
        if (g == InputGroup::Instruction) {
          require_finite(col.instruction(i), width, col.where(), ce.episode_id, k, "instruction");
          std::copy(col.instruction(i), col.instruction(i) + width, out_row);
        } else if (g == InputGroup::Vision) {
          const float* v = col.decision(i, k) + col.vision_offset();
          require_finite(v, width, col.where(), ce.episode_id, k, "vision");
          std::copy(v, v + width, out_row);
        } else {
          const float* h = col.decision(i, k) + hidden_at;
          require_finite(h, width, col.where(), ce.episode_id, k, "hidden");
          if (c.kind != HeadKind::Latte) {
            std::copy(h, h + width, out_row);
            continue;
          }
          const int averaged = std::min(static_cast<int>(k) + 1, c.latte.average);
          std::vector<const float*> history;
          for (int j = static_cast<int>(k) - averaged + 1; j <= static_cast<int>(k); ++j)
            history.push_back(col.decision(i, static_cast<size_t>(j)) + hidden_at);
          mean_of_rows(history.data(), averaged, width, out_row);
        }
      }
      e.groups.push_back(std::move(rows));
    }
    out.push_back(std::move(e));
  }
  return out;
}

EpisodeSplit split_episodes(std::vector<HeadEpisode> episodes, uint64_t seed, double val_fraction,
                            double test_fraction) {
  if (!(val_fraction >= 0 && test_fraction >= 0 && val_fraction + test_fraction < 1))
    throw Error("stop-head train: validation and test fractions must be >= 0 and sum below 1");
  // By episode id: an episode collected from both sources lands in one part.
  std::vector<int64_t> ids;
  for (const auto& e : episodes) ids.push_back(e.episode_id);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  uint64_t state = seed ^ 0x5EED5EED5EED5EEDull;
  for (size_t i = ids.size(); i > 1; --i) std::swap(ids[i - 1], ids[splitmix64(&state) % i]);
  const auto n = ids.size();
  const auto n_val = static_cast<size_t>(std::llround(val_fraction * static_cast<double>(n)));
  const auto n_test = static_cast<size_t>(std::llround(test_fraction * static_cast<double>(n)));
  std::map<int64_t, int> part_of;  // 0 train, 1 val, 2 test
  for (size_t i = 0; i < n; ++i) part_of[ids[i]] = i < n_val ? 1 : i < n_val + n_test ? 2 : 0;
  std::stable_sort(
      episodes.begin(), episodes.end(),
      [](const HeadEpisode& a, const HeadEpisode& b) { return a.episode_id < b.episode_id; });
  EpisodeSplit split;
  for (auto& e : episodes) {
    const int part = part_of[e.episode_id];
    (part == 1 ? split.val : part == 2 ? split.test : split.train).push_back(std::move(e));
  }
  return split;
}

void fit_standardisation(const HeadConfig& c, const std::vector<HeadEpisode>& train,
                         HeadWeights& weights) {
  const auto groups = input_groups(c);
  for (size_t g = 0; g < groups.size(); ++g) {
    const int width = group_width(c, groups[g]);
    std::vector<double> sum(static_cast<size_t>(width), 0.0), squares(sum);
    size_t rows = 0;
    for (const HeadEpisode& e : train) {
      for (int k = 0; k < e.decisions; ++k) {
        const float* row = e.groups[g].data() + static_cast<size_t>(k) * width;
        for (int d = 0; d < width; ++d) {
          sum[d] += row[d];
          squares[d] += double(row[d]) * double(row[d]);
        }
      }
      rows += static_cast<size_t>(e.decisions);
    }
    if (rows == 0) throw Error("stop-head train: no training decisions");
    auto& mean = weights.tensors.at(parameter_index(c, norm_name(groups[g], "mean")));
    auto& scale = weights.tensors.at(parameter_index(c, norm_name(groups[g], "scale")));
    for (int d = 0; d < width; ++d) {
      const double m = sum[d] / static_cast<double>(rows);
      const double var = std::max(0.0, squares[d] / static_cast<double>(rows) - m * m);
      const double sd = std::sqrt(var);
      mean[d] = static_cast<float>(m);
      scale[d] = sd > 1e-6 * (std::fabs(m) + 1e-6) ? static_cast<float>(1.0 / sd) : 0.0f;
    }
  }
}

HeadBatch decision_batch(const HeadConfig& c, const HeadWeights& w,
                         const std::vector<HeadEpisode>& episodes, const std::vector<RowRef>& rows,
                         int graph_rows, float weight) {
  if (static_cast<int>(rows.size()) > graph_rows)
    throw Error("stop head: a batch of " + std::to_string(rows.size()) + " rows exceeds " +
                std::to_string(graph_rows));
  HeadBatch b = empty_batch(c, graph_rows);
  b.real_rows = static_cast<int>(rows.size());
  for (size_t r = 0; r < rows.size(); ++r) {
    put_row(c, w, episodes.at(rows[r].episode), rows[r].decision, static_cast<int>(r), b);
    b.row_weights[r] = weight;
  }
  return b;
}

HeadBatch sequence_batch(const HeadConfig& c, const HeadWeights& w,
                         const std::vector<HeadEpisode>& episodes,
                         const std::vector<size_t>& episode_indices, int graph_rows, float weight) {
  HeadBatch b = empty_batch(c, graph_rows);
  b.positions.assign(static_cast<size_t>(graph_rows), 0);
  const auto n = static_cast<size_t>(graph_rows);
  b.mask.assign(n * n, -std::numeric_limits<float>::infinity());
  int row = 0;
  for (size_t index : episode_indices) {
    const HeadEpisode& e = episodes.at(index);
    if (row + e.decisions > graph_rows)
      throw Error("stop head: episodes of " + std::to_string(row + e.decisions) +
                  " decisions exceed a batch of " + std::to_string(graph_rows) + " rows");
    for (int t = 0; t < e.decisions; ++t) {
      const int q = row + t;
      put_row(c, w, e, t, q, b);
      b.row_weights[static_cast<size_t>(q)] = weight;
      b.positions[static_cast<size_t>(q)] = std::min(t, c.latte.buffer - 1);
      for (int j = std::max(0, t - c.latte.buffer + 1); j <= t; ++j)
        b.mask[static_cast<size_t>(q) * n + static_cast<size_t>(row + j)] = 0.0f;
    }
    row += e.decisions;
  }
  b.real_rows = row;
  for (int q = row; q < graph_rows; ++q)
    b.mask[static_cast<size_t>(q) * n + static_cast<size_t>(q)] = 0.0f;
  return b;
}

}  // namespace edgevln::stop
