// remarl/train/metrics.hpp — the metrics table of a training run and its CSV file.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_METRICS_HPP
#define REMARL_TRAIN_METRICS_HPP

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// A metric a training session reports beyond the base columns: each learner names its own
/// (the PPO family: actor_loss, critic_loss, entropy, approx_kl before the level steps,
/// update_flops after them), so the training layer knows no algorithm.
struct MetricSpec {
  enum class Kind {
    kTotal,  ///< summed over the whole run (a cost axis, like gradient_evaluations)
    kMean,   ///< averaged over the updates since the last evaluation (like a loss)
    kMax,    ///< the largest value of the updates since the last evaluation (a NaN value sticks)
  };
  std::string name;  ///< the metrics.csv column
  Kind kind = Kind::kMean;
  /// Logged before the `level_step_k` columns (a learner's statistics) instead of after them.
  bool before_level_steps = false;
};

/// The columns every training run logs first, in file order (docs/training.md#metrics): the
/// schedule, the cost counter, the greedy evaluation and the training return.
inline const std::vector<std::string>& base_metrics_columns() {
  static const std::vector<std::string> columns = {"env_steps",      "wall_seconds", "gradient_evaluations",
                                                   "eval_win_rate",  "eval_draw_rate", "eval_return",
                                                   "train_return"};
  return columns;
}

/// The order of the session's metrics in the file: those `before_level_steps` first, then the
/// others, each group in the session's order. Returns indices into `session`.
inline std::vector<std::size_t> metric_order(const std::vector<MetricSpec>& session) {
  std::vector<std::size_t> order;
  for (int pass = 0; pass < 2; ++pass)
    for (std::size_t m = 0; m < session.size(); ++m)
      if (session[m].before_level_steps == (pass == 0)) order.push_back(m);
  return order;
}

/// The base columns, the session's metrics `before_level_steps`, one `level_step_<k>` column
/// per recursion level k = 1..levels (`levels` = 0 for algorithms that do not recurse), then
/// the session's other metrics.
inline std::vector<std::string> metrics_columns(int levels, const std::vector<MetricSpec>& session = {}) {
  std::vector<std::string> c = base_metrics_columns();
  const std::vector<std::size_t> order = metric_order(session);
  std::size_t next = 0;
  for (; next < order.size() && session[order[next]].before_level_steps; ++next) c.push_back(session[order[next]].name);
  for (int k = 1; k <= levels; ++k) c.push_back("level_step_" + std::to_string(k));
  for (; next < order.size(); ++next) c.push_back(session[order[next]].name);
  return c;
}

/// A table of numeric rows with named columns; NaN means "no value" and is written as an
/// empty CSV field (e.g. train_return before the first training episode ended).
///
/// Formatting is a pure function of the bits of each value, so two runs that compute the same
/// doubles write byte-identical files: integral values below 2^53 print as integers, others
/// with `%.9g` (enough to round-trip a float), `wall_seconds` with 3 decimals.
class MetricsTable {
 public:
  MetricsTable() = default;
  explicit MetricsTable(std::vector<std::string> columns) : columns_(std::move(columns)) {
    REMARL_CHECK(!columns_.empty(), "remarl::MetricsTable: needs at least one column");
  }

  [[nodiscard]] const std::vector<std::string>& columns() const noexcept { return columns_; }
  [[nodiscard]] const std::vector<std::vector<double>>& rows() const noexcept { return rows_; }
  [[nodiscard]] std::size_t num_rows() const noexcept { return rows_.size(); }

  /// Index of `name`; throws naming the known columns when absent.
  [[nodiscard]] std::size_t column(std::string_view name) const {
    for (std::size_t i = 0; i < columns_.size(); ++i)
      if (columns_[i] == name) return i;
    std::string known;
    for (const auto& c : columns_) known += (known.empty() ? "" : ", ") + c;
    detail::fail("remarl::MetricsTable: no column '", name, "' (columns: ", known, ")");
  }

  /// Appends one row; its length must equal the number of columns.
  void add_row(std::vector<double> row) {
    REMARL_CHECK(row.size() == columns_.size(), "remarl::MetricsTable: row has ", row.size(), " values vs ",
                 columns_.size(), " columns");
    rows_.push_back(std::move(row));
  }
  /// Keeps only the first `n` rows (used when a resumed run rewinds to its checkpoint).
  void truncate(std::size_t n) {
    if (n < rows_.size()) rows_.resize(n);
  }

  /// The header line, with a trailing newline.
  [[nodiscard]] std::string header_line() const {
    std::string s;
    for (std::size_t i = 0; i < columns_.size(); ++i) s += (i ? "," : "") + columns_[i];
    return s + "\n";
  }
  /// Row `r` as one CSV line, with a trailing newline.
  [[nodiscard]] std::string row_line(std::size_t r) const {
    std::string s;
    for (std::size_t i = 0; i < columns_.size(); ++i) {
      if (i) s += ',';
      s += format(rows_[r][i], columns_[i] == "wall_seconds");
    }
    return s + "\n";
  }
  /// The whole table as CSV text.
  [[nodiscard]] std::string to_csv() const {
    std::string s = header_line();
    for (std::size_t r = 0; r < rows_.size(); ++r) s += row_line(r);
    return s;
  }

  /// Formats one value as written to the CSV file.
  [[nodiscard]] static std::string format(double v, bool seconds = false) {
    if (std::isnan(v)) return {};
    char buf[64];
    if (seconds) {
      std::snprintf(buf, sizeof(buf), "%.3f", v);
    } else if (std::isfinite(v) && v == std::floor(v) && std::fabs(v) < 9007199254740992.0) {
      std::snprintf(buf, sizeof(buf), "%lld", static_cast<long long>(v));
    } else {
      std::snprintf(buf, sizeof(buf), "%.9g", v);
    }
    return buf;
  }

 private:
  std::vector<std::string> columns_;
  std::vector<std::vector<double>> rows_;
};

/// Writes a MetricsTable to a CSV file as rows arrive: `rewrite` replaces the file with the
/// whole table (a temporary file renamed over it, so a kill never leaves half a header), and
/// `append_last` adds the newest row and flushes it, so a killed run keeps every row it logged.
class MetricsCsvWriter {
 public:
  explicit MetricsCsvWriter(std::filesystem::path file) : file_(std::move(file)) {}

  [[nodiscard]] const std::filesystem::path& file() const noexcept { return file_; }

  /// Replaces the file with `table` (header and all rows).
  void rewrite(const MetricsTable& table) const {
    const std::filesystem::path tmp = file_.string() + ".tmp";
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      REMARL_CHECK(out.good(), "remarl::MetricsCsvWriter: cannot open '", tmp.string(), "' for writing");
      out << table.to_csv();
      out.flush();
      REMARL_CHECK(out.good(), "remarl::MetricsCsvWriter: cannot write '", tmp.string(), "'");
    }
    std::error_code ec;
    std::filesystem::rename(tmp, file_, ec);
    REMARL_CHECK(!ec, "remarl::MetricsCsvWriter: cannot rename '", tmp.string(), "' to '", file_.string(),
                 "': ", ec.message());
  }

  /// Appends the last row of `table` to the file.
  void append_last(const MetricsTable& table) const {
    REMARL_CHECK(table.num_rows() > 0, "remarl::MetricsCsvWriter: append_last on an empty table");
    std::ofstream out(file_, std::ios::binary | std::ios::app);
    REMARL_CHECK(out.good(), "remarl::MetricsCsvWriter: cannot open '", file_.string(), "' for appending");
    out << table.row_line(table.num_rows() - 1);
    out.flush();
    REMARL_CHECK(out.good(), "remarl::MetricsCsvWriter: cannot write '", file_.string(), "'");
  }

 private:
  std::filesystem::path file_;
};

/// Parses CSV text written by MetricsTable (header line, then numeric rows; empty = NaN).
inline MetricsTable parse_metrics_csv(const std::string& text, std::string_view name = "metrics.csv") {
  std::istringstream in(text);
  std::string line;
  REMARL_CHECK(static_cast<bool>(std::getline(in, line)), "remarl::parse_metrics_csv: '", name,
               "' is empty (expected a header line)");
  auto split = [](const std::string& l) {
    std::vector<std::string> out(1);
    for (char c : l) {
      if (c == ',') out.emplace_back();
      else out.back() += c;
    }
    return out;
  };
  MetricsTable table(split(line));
  std::size_t lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    const auto fields = split(line);
    REMARL_CHECK(fields.size() == table.columns().size(), "remarl::parse_metrics_csv: '", name, "' line ", lineno,
                 " has ", fields.size(), " fields vs ", table.columns().size(), " columns");
    std::vector<double> row;
    for (const auto& f : fields) row.push_back(f.empty() ? std::numeric_limits<double>::quiet_NaN() : std::stod(f));
    table.add_row(std::move(row));
  }
  return table;
}

}  // namespace remarl

#endif  // REMARL_TRAIN_METRICS_HPP
