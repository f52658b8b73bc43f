// remarl-train: progress on stderr (a bar on a terminal, one plain line per evaluation otherwise).
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_TRAIN_PROGRESS_HPP
#define REMARL_EXAMPLES_TRAIN_PROGRESS_HPP

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#include "remarl/train/experiment.hpp"

namespace remarl_train {

/// Formats 1234567 as "1.23M", 4321 as "4.32k".
inline std::string si(double v) {
  char buf[32];
  if (v >= 1e9) std::snprintf(buf, sizeof(buf), "%.2fG", v / 1e9);
  else if (v >= 1e6) std::snprintf(buf, sizeof(buf), "%.2fM", v / 1e6);
  else if (v >= 1e3) std::snprintf(buf, sizeof(buf), "%.1fk", v / 1e3);
  else std::snprintf(buf, sizeof(buf), "%.0f", v);
  return buf;
}

/// Formats seconds as "1h02m", "7m12s", "42s".
inline std::string duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char buf[32];
  const long t = std::lround(s);
  if (t >= 3600) std::snprintf(buf, sizeof(buf), "%ldh%02ldm", t / 3600, (t % 3600) / 60);
  else if (t >= 60) std::snprintf(buf, sizeof(buf), "%ldm%02lds", t / 60, t % 60);
  else std::snprintf(buf, sizeof(buf), "%lds", t);
  return buf;
}

/// Writes progress to a FILE* (stderr): a redrawn bar when it is a terminal ("bar"), one
/// line per evaluation otherwise ("plain"), or nothing ("none"). "auto" picks by isatty.
class ProgressReporter {
 public:
  /// `wins`: the env family's episodes can be won (EnvFamily::wins); otherwise no win rate is shown.
  ProgressReporter(std::string mode, std::string label, std::FILE* out = stderr, bool wins = true)
      : label_(std::move(label)), out_(out), wins_(wins) {
    if (mode == "auto") mode = ::isatty(::fileno(out_)) ? "bar" : "plain";
    mode_ = mode;
  }

  void operator()(const remarl::ExperimentProgress& p) {
    if (mode_ == "none") return;
    if (p.resumed) {
      // The rate counts only this process's steps.
      resume_steps_ = p.env_steps;
      resume_wall_ = p.wall_seconds;
      line(p, "resumed");
      return;
    }
    if (first_) {
      first_ = false;
      resume_steps_ = p.env_steps;
      resume_wall_ = p.wall_seconds;
    }
    const double dt = p.wall_seconds - resume_wall_;
    const double rate = dt > 0 ? static_cast<double>(p.env_steps - resume_steps_) / dt : 0.0;
    const double eta = rate > 0 ? std::max(0.0, static_cast<double>(p.total_steps - p.env_steps) / rate) : NAN;
    if (mode_ == "plain") {
      if (p.evaluated) line(p, "eval");
      return;
    }
    const auto now = std::chrono::steady_clock::now();
    const bool finished = p.env_steps >= p.total_steps;
    if (!p.evaluated && !finished && now - last_draw_ < std::chrono::milliseconds(200)) return;
    last_draw_ = now;
    const double frac = std::min(1.0, static_cast<double>(p.env_steps) / static_cast<double>(p.total_steps));
    const int width = 24, filled = static_cast<int>(frac * width);
    std::string bar(static_cast<std::size_t>(filled), '#');
    bar += std::string(static_cast<std::size_t>(width - filled), '.');
    char win[48] = "-";
    if (wins_ && std::isfinite(p.last_win_rate)) std::snprintf(win, sizeof(win), "%.2f", p.last_win_rate);
    if (!wins_ && std::isfinite(p.last_return)) std::snprintf(win, sizeof(win), "%.1f", p.last_return);
    std::fprintf(out_, "\r\033[K%s [%s] %s/%s steps  %s steps/s  ETA %s  eval %s %s", label_.c_str(), bar.c_str(),
                 si(static_cast<double>(p.env_steps)).c_str(), si(static_cast<double>(p.total_steps)).c_str(),
                 si(rate).c_str(), duration(eta).c_str(), wins_ ? "win" : "return", win);
    if (finished && p.evaluated) std::fprintf(out_, "\n");
    std::fflush(out_);
  }

  [[nodiscard]] const std::string& mode() const noexcept { return mode_; }

 private:
  void line(const remarl::ExperimentProgress& p, const char* what) {
    const double dt = p.wall_seconds - resume_wall_;
    const double rate = dt > 0 ? static_cast<double>(p.env_steps - resume_steps_) / dt : 0.0;
    char win[48] = "";
    if (wins_) std::snprintf(win, sizeof(win), "eval win rate %.3f, ", p.last_win_rate);
    std::fprintf(out_, "remarl-train: %s %s: %lld/%lld env steps, %s steps/s, %seval return %.3f, elapsed %s\n",
                 label_.c_str(), what, static_cast<long long>(p.env_steps), static_cast<long long>(p.total_steps),
                 si(rate).c_str(), win, p.last_return, duration(p.wall_seconds).c_str());
    std::fflush(out_);
  }

  std::string mode_, label_;
  std::FILE* out_;
  bool wins_ = true;
  bool first_ = true;
  std::int64_t resume_steps_ = 0;
  double resume_wall_ = 0.0;
  std::chrono::steady_clock::time_point last_draw_{};
};

}  // namespace remarl_train

#endif  // REMARL_EXAMPLES_TRAIN_PROGRESS_HPP
