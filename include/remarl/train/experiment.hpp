// remarl/train/experiment.hpp — one seed's training run: updates, evaluations, metrics, checkpoints, resume.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_EXPERIMENT_HPP
#define REMARL_TRAIN_EXPERIMENT_HPP

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/train/checkpoint.hpp"
#include "remarl/train/checkpoint_bound.hpp"
#include "remarl/train/evaluate.hpp"  // EvalReport
#include "remarl/core/load_checks.hpp"
#include "remarl/train/metrics.hpp"
#include "remarl/train/stop_request.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// What one training update (one rollout + the algorithm's update on it) reports.
struct UpdateReport {
  /// Environment steps collected by this update (copies × rollout length).
  std::int64_t env_steps = 0;
  /// Actor + critic minibatch gradient computations done by this update (all levels).
  std::int64_t gradient_evaluations = 0;
  /// `level_steps[k-1] = ||theta^(k) - theta^(k-1)||` for recursive algorithms, else empty.
  std::vector<double> level_steps;
  /// Sum of the team returns of the training episodes that ended during this update, and their count.
  double train_return_sum = 0.0;
  std::int64_t train_episodes = 0;
  /// This update's value of each of the session's `metrics()`, in that order (its losses and
  /// statistics, e.g. PPO's actor_loss, are among them: the Experiment knows no algorithm).
  std::vector<double> metrics;
};

/// A type-erased algorithm × environment pair: the plug-in point of the harness. An
/// implementation owns its learner, its training and evaluation env copies, its RNG streams
/// and its thread pool.
///
/// Resume contract: `save` writes (under `prefix`) everything `update` depends on except the
/// training environments' in-flight episodes: parameters, optimiser moments, counters and RNG
/// streams; `reseed(s)` restarts every training copy from seed `s` and forgets in-flight
/// episode statistics. The Experiment calls `reseed` at every checkpoint boundary, in the
/// uninterrupted run and in the resumed one alike, so both continue from identical states.
class TrainingSession {
 public:
  virtual ~TrainingSession() = default;
  /// Number of `level_step_k` columns (K for recursive algorithms, 0 otherwise).
  [[nodiscard]] virtual int recursion_levels() const = 0;
  /// The session's own metrics (none by default): those `before_level_steps` logged before the
  /// level_step columns, the others after them (metrics_columns).
  [[nodiscard]] virtual std::vector<MetricSpec> metrics() const { return {}; }
  /// Collects one rollout and runs one update on it.
  virtual UpdateReport update() = 0;
  /// Greedy evaluation for `episodes` episodes on env copies seeded from `seed` (no effect on training).
  virtual EvalReport evaluate(std::int64_t episodes, std::uint64_t seed) = 0;
  /// Restarts every training env copy from `seed` (a deterministic re-seed at an update boundary).
  virtual void reseed(std::uint64_t seed) = 0;
  virtual void save(CheckpointWriter& w, std::string_view prefix) const = 0;
  /// The bytes by which `save` can outgrow what it writes for the session as constructed: replay
  /// or episode buffers at full capacity ({0, ""} when everything saved has a fixed size:
  /// parameters, optimiser moments, target networks, counters, RNG streams). Every session
  /// reports it: it sizes the bound of the checkpoint a resume reads (Experiment::checkpoint_bound).
  [[nodiscard]] virtual CheckpointGrowth checkpoint_growth() const = 0;
  /// Reads what `save` wrote and checks it (untrusted input: throw remarl::Error naming the entry).
  virtual void load(const CheckpointReader& r, std::string_view prefix) = 0;
  /// After `load`, with the Experiment's own counters from the same checkpoint: throws
  /// remarl::Error when the session's counters disagree with them (e.g. a runner's env steps,
  /// a learner's iteration count). The default checks nothing.
  virtual void check_loaded(std::int64_t updates, std::int64_t env_steps) const {
    (void)updates, (void)env_steps;
  }
  /// Plays one greedy episode from a reset seeded with `seed` and writes its replay to `file` in
  /// the environment family's replay format (remarl-train --play DIR --record FILE). Sessions
  /// whose environments have no replay format keep this default, which throws.
  /// The trained policy's greedy actions for a batch of agent observations (obs_dim × columns,
  /// agent columns as the environment writes them), e.g. for a policy loaded from a checkpoint
  /// (remarl.load_policy in Python). Sessions that cannot act outside their own loops keep these
  /// defaults, which throw.
  virtual void act_greedy(const Matrix& obs, const FlagMatrix& masks, VectorI& actions) {
    (void)obs, (void)masks, (void)actions;
    detail::fail("remarl::TrainingSession: this session's policy cannot act on given observations (discrete actions)");
  }
  virtual void act_greedy(const Matrix& obs, Matrix& actions) {
    (void)obs, (void)actions;
    detail::fail("remarl::TrainingSession: this session's policy cannot act on given observations (continuous actions)");
  }
  virtual void record_episode(const std::filesystem::path& file, std::uint64_t seed) {
    (void)seed;
    detail::fail("remarl::TrainingSession: this session cannot record episodes (asked to write '", file.string(),
                 "'); its environment family has no replay format");
  }
};

/// Settings of one seed's run that the Experiment itself reads.
struct ExperimentOptions {
  std::int64_t total_steps = 1'000'000;   ///< stop after at least this many env steps
  std::int64_t eval_every = 50'000;       ///< evaluate when env steps cross a multiple of this
  std::int64_t eval_episodes = 32;        ///< greedy episodes per evaluation
  std::int64_t checkpoint_every = 10;     ///< checkpoint every this many updates (and at the end)
  std::uint64_t seed = 0;                 ///< the run seed
  std::filesystem::path run_dir;          ///< holds metrics.csv and checkpoints/
  std::string fingerprint;                ///< resolved settings; a resume must present the same
  /// Resume from `previous.ckpt` (the checkpoint before the latest) instead of `latest.ckpt`,
  /// e.g. when the latest fails its checksum (remarl-train --resume-previous).
  bool resume_previous = false;
  /// Size bound of the checkpoint file a resume reads; 0 (remarl-train's choice): the bound
  /// derived from the run's settings and the session's sizes (Experiment::checkpoint_bound).
  std::uint64_t max_checkpoint_bytes = 0;
  /// Describes how a checkpoint's fingerprint (`stored`) differs from this run's (`ours`), for
  /// the mismatch error (remarl-train names the settings that differ); empty: both are printed.
  std::function<std::string(const std::string& stored, const std::string& ours)> fingerprint_diff;
  /// False on the helper ranks of a data-parallel run (docs/distributed.md): the process takes
  /// part in every update (the session's collectives) but writes no file (metrics.csv,
  /// checkpoints) and runs no evaluation; the primary rank (0) does both. A resume reads the
  /// checkpoint on every rank.
  bool primary = true;
};

/// What progress callbacks see.
struct ExperimentProgress {
  std::int64_t env_steps = 0, total_steps = 0, updates = 0;
  double wall_seconds = 0.0;
  double last_win_rate = std::numeric_limits<double>::quiet_NaN();
  double last_return = std::numeric_limits<double>::quiet_NaN();
  bool evaluated = false;  ///< true when this call follows an evaluation
  bool resumed = false;    ///< true on the first call of a resumed run
};

/// Runs one seed of a training session to completion, logging metrics.csv and checkpoints, or
/// continues it from `run_dir/checkpoints/latest.ckpt`. Before each checkpoint is written, the
/// one it replaces becomes `previous.ckpt` (both renames are atomic), so a corrupt latest
/// checkpoint still leaves an intact earlier one to resume from (`resume_previous`).
///
/// Schedule: an evaluation at 0 steps, then whenever env steps cross a multiple of
/// `eval_every`, and at the end; a checkpoint at 0 updates, every `checkpoint_every` updates
/// and at the end. A resumed run rewrites metrics.csv from the rows stored in the checkpoint
/// (dropping rows logged after it) and then produces the same rows, bit for bit, as the run
/// that was killed would have (wall_seconds apart).
class Experiment {
 public:
  using Callback = std::function<void(const ExperimentProgress&)>;

  Experiment(TrainingSession& session, ExperimentOptions options) : session_(session), opt_(std::move(options)) {
    REMARL_CHECK(opt_.total_steps > 0, "remarl::Experiment: total_steps is ", opt_.total_steps, ", expected > 0");
    REMARL_CHECK(opt_.eval_every > 0, "remarl::Experiment: eval_every is ", opt_.eval_every, ", expected > 0");
    REMARL_CHECK(opt_.eval_episodes > 0, "remarl::Experiment: eval_episodes is ", opt_.eval_episodes,
                 ", expected > 0");
    REMARL_CHECK(opt_.checkpoint_every > 0, "remarl::Experiment: checkpoint_every is ", opt_.checkpoint_every,
                 ", expected > 0");
    metrics_ = session_.metrics();
    const std::vector<std::string> plain = metrics_columns(session_.recursion_levels());
    for (std::size_t m = 0; m < metrics_.size(); ++m) {
      const bool repeated = std::find(plain.begin(), plain.end(), metrics_[m].name) != plain.end() ||
                            std::any_of(metrics_.begin(), metrics_.begin() + static_cast<std::ptrdiff_t>(m),
                                        [&](const MetricSpec& o) { return o.name == metrics_[m].name; });
      REMARL_CHECK(!repeated, "remarl::Experiment: the session's metric '", metrics_[m].name,
                   "' repeats a metrics column; give it another name");
    }
    order_ = metric_order(metrics_);
    std::vector<std::string> columns = metrics_columns(session_.recursion_levels(), metrics_);
    metric_totals_.assign(metrics_.size(), 0.0);
    acc_metrics_.assign(metrics_.size(), 0.0);
    acc_metric_counts_.assign(metrics_.size(), 0.0);
    table_ = MetricsTable(std::move(columns));
  }

  /// Path of the latest checkpoint of a run.
  [[nodiscard]] static std::filesystem::path checkpoint_path(const std::filesystem::path& run_dir) {
    return run_dir / "checkpoints" / "latest.ckpt";
  }
  /// Path of the checkpoint written before the latest one (absent until the second checkpoint).
  [[nodiscard]] static std::filesystem::path previous_checkpoint_path(const std::filesystem::path& run_dir) {
    return run_dir / "checkpoints" / "previous.ckpt";
  }
  [[nodiscard]] std::filesystem::path metrics_path() const { return opt_.run_dir / "metrics.csv"; }
  [[nodiscard]] const MetricsTable& metrics() const noexcept { return table_; }
  [[nodiscard]] std::int64_t env_steps() const noexcept { return env_steps_; }
  [[nodiscard]] std::int64_t updates() const noexcept { return updates_; }

  /// Called after every update (and after each evaluation, with `evaluated` set).
  void on_progress(Callback cb) { progress_ = std::move(cb); }

  /// True when the last run() returned early on a stop request (request_stop) after writing a
  /// checkpoint at an update boundary: `run(true)` continues it.
  [[nodiscard]] bool stopped() const noexcept { return stopped_; }
  /// The checkpoint the last resume read (latest.ckpt, or previous.ckpt when asked for or when
  /// latest.ckpt was missing: resumed_from_previous() then says so); empty before any resume.
  [[nodiscard]] const std::filesystem::path& resumed_from() const noexcept { return resumed_from_; }
  [[nodiscard]] bool resumed_from_previous() const noexcept {
    return !resumed_from_.empty() && resumed_from_ == previous_checkpoint_path(opt_.run_dir);
  }

  /// An upper bound on this run's checkpoint file (what a resume reads is refused above it,
  /// before it is read) and what sets it: kCheckpointBoundFactor × (the checkpoint of the run as
  /// built, the session's buffers at full capacity, the metrics rows of total_steps /
  /// eval_every evaluations) + kCheckpointBoundSlack; ExperimentOptions::max_checkpoint_bytes
  /// when set. Computed at the first call, which must come before the session is trained or
  /// loaded (run(true) calls it first).
  [[nodiscard]] const CheckpointBound& checkpoint_bound() const {
    if (bound_.bytes == 0) bound_ = compute_checkpoint_bound();
    return bound_;
  }

  /// Trains from scratch (`resume` false) or continues from the run's checkpoint (`resume` true).
  /// Returns true when the run was already complete (resume of a finished run). A stop request
  /// (stop_request.hpp) ends the loop after the current update with a checkpoint (stopped()).
  bool run(bool resume) {
    start_ = std::chrono::steady_clock::now();
    stopped_ = false;
    const MetricsCsvWriter csv(metrics_path());
    if (resume) {
      if (load_checkpoint()) return true;
      if (opt_.primary) csv.rewrite(table_);
      session_.reseed(boundary_seed(updates_));
      report(false, true);
    } else {
      session_.reseed(boundary_seed(0));
      if (opt_.primary) csv.rewrite(table_);  // header
      evaluate_and_log(csv);
      save_checkpoint(false);
    }
    while (env_steps_ < opt_.total_steps) {
      const UpdateReport u = session_.update();
      REMARL_CHECK(u.env_steps > 0, "remarl::Experiment: an update collected ", u.env_steps,
                   " env steps, expected > 0");
      ++updates_;
      env_steps_ += u.env_steps;
      gradient_evaluations_ += u.gradient_evaluations;
      accumulate(u);
      const bool done = env_steps_ >= opt_.total_steps;
      if (done || env_steps_ >= next_eval_) evaluate_and_log(csv);
      else report(false, false);
      if (done || updates_ % opt_.checkpoint_every == 0) {
        save_checkpoint(done);
        if (!done) session_.reseed(boundary_seed(updates_));
      } else if (stop_requested() != 0) {
        // Off the checkpoint schedule: the resumed run reseeds here as the stopped one would
        // not have, so it continues from a valid state but not bit for bit (docs/training.md).
        save_checkpoint(false);
        session_.reseed(boundary_seed(updates_));
      }
      if (!done && stop_requested() != 0) {
        stopped_ = true;
        return false;
      }
    }
    return false;
  }

 private:
  // Seed of the training env copies from update `u` on: a pure function of (run seed, u).
  [[nodiscard]] std::uint64_t boundary_seed(std::int64_t u) const {
    Rng r = Rng::stream(opt_.seed, 0x7E5EEDULL + static_cast<std::uint64_t>(u));
    return r();
  }

  [[nodiscard]] double wall() const {
    return wall_offset_ + std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

  void accumulate(const UpdateReport& u) {
    acc_updates_ += 1;
    const std::size_t levels = static_cast<std::size_t>(session_.recursion_levels());
    REMARL_CHECK(u.level_steps.size() == levels, "remarl::Experiment: update reported ", u.level_steps.size(),
                 " level steps vs ", levels, " recursion levels");
    acc_levels_.resize(levels, 0.0);
    acc_level_counts_.resize(levels, 0.0);
    // A NaN value is "none this update" (an off-policy session before its first iteration): it
    // is left out of the mean rather than making the whole row NaN.
    for (std::size_t k = 0; k < levels; ++k)
      if (!std::isnan(u.level_steps[k])) {
        acc_levels_[k] += u.level_steps[k];
        acc_level_counts_[k] += 1.0;
      }
    acc_return_ += u.train_return_sum;
    acc_episodes_ += u.train_episodes;
    REMARL_CHECK(u.metrics.size() == metrics_.size(), "remarl::Experiment: update reported ", u.metrics.size(),
                 " metric values vs ", metrics_.size(), " metrics the session declares");
    for (std::size_t m = 0; m < metrics_.size(); ++m) {
      if (metrics_[m].kind == MetricSpec::Kind::kTotal) metric_totals_[m] += u.metrics[m];
      if (metrics_[m].kind == MetricSpec::Kind::kMax) {
        // acc_updates_ counts this update already: 1 = the first since the last row. A NaN sticks.
        double& acc = acc_metrics_[m];
        if (acc_updates_ == 1 || (!std::isnan(acc) && (std::isnan(u.metrics[m]) || u.metrics[m] > acc)))
          acc = u.metrics[m];
      } else if (!std::isnan(u.metrics[m])) {
        // A NaN value is "none this update" (an off-policy session before its first iteration):
        // it is left out of the mean rather than making the whole row NaN.
        acc_metrics_[m] += u.metrics[m];
        acc_metric_counts_[m] += 1.0;
      }
    }
  }

  void evaluate_and_log(const MetricsCsvWriter& csv) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    // Evaluation copies are seeded per evaluation index: independent of the training streams.
    const auto eval_index = static_cast<std::uint64_t>(table_.num_rows());
    // A helper rank of a data-parallel run keeps the schedule but neither evaluates nor logs.
    const EvalReport e = opt_.primary
                             ? session_.evaluate(opt_.eval_episodes, Rng::stream(opt_.seed, 0xE7A1ULL + eval_index)())
                             : EvalReport{nan, nan, nan, 0, nan, nan};
    auto mean = [&](double s, double count) { return count > 0 ? s / count : nan; };
    std::vector<double> row = {static_cast<double>(env_steps_),
                               wall(),
                               static_cast<double>(gradient_evaluations_),
                               e.win_rate,
                               e.draw_rate,
                               e.mean_return,
                               acc_episodes_ > 0 ? acc_return_ / static_cast<double>(acc_episodes_) : nan};
    auto metric = [&](std::size_t m) {
      switch (metrics_[m].kind) {
        case MetricSpec::Kind::kTotal: return metric_totals_[m];
        case MetricSpec::Kind::kMax: return acc_updates_ > 0 ? acc_metrics_[m] : nan;
        case MetricSpec::Kind::kMean: break;
      }
      return mean(acc_metrics_[m], acc_metric_counts_[m]);
    };
    std::size_t next = 0;  // the session's metrics in file order (metrics_columns)
    for (; next < order_.size() && metrics_[order_[next]].before_level_steps; ++next) row.push_back(metric(order_[next]));
    const std::size_t levels = static_cast<std::size_t>(session_.recursion_levels());
    acc_levels_.resize(levels, 0.0);
    acc_level_counts_.resize(levels, 0.0);
    for (std::size_t k = 0; k < levels; ++k) row.push_back(mean(acc_levels_[k], acc_level_counts_[k]));
    for (; next < order_.size(); ++next) row.push_back(metric(order_[next]));
    table_.add_row(std::move(row));
    if (opt_.primary) csv.append_last(table_);
    last_win_ = e.win_rate;
    last_return_ = e.mean_return;
    next_eval_ = (env_steps_ / opt_.eval_every + 1) * opt_.eval_every;
    acc_updates_ = acc_episodes_ = 0;
    acc_return_ = 0.0;
    std::fill(acc_levels_.begin(), acc_levels_.end(), 0.0);
    std::fill(acc_level_counts_.begin(), acc_level_counts_.end(), 0.0);
    std::fill(acc_metrics_.begin(), acc_metrics_.end(), 0.0);
    std::fill(acc_metric_counts_.begin(), acc_metric_counts_.end(), 0.0);
    report(true, false);
  }

  void report(bool evaluated, bool resumed) {
    if (!progress_) return;
    ExperimentProgress p;
    p.env_steps = env_steps_;
    p.total_steps = opt_.total_steps;
    p.updates = updates_;
    p.wall_seconds = wall();
    p.last_win_rate = last_win_;
    p.last_return = last_return_;
    p.evaluated = evaluated;
    p.resumed = resumed;
    progress_(p);
  }

  void save_checkpoint(bool finished) {
    if (!opt_.primary) return;
    // The new checkpoint goes to latest.ckpt.tmp (fsync'ed) before latest.ckpt is renamed to
    // previous.ckpt and the new one renamed into place: the two are never one file, and a
    // kill between the renames leaves previous.ckpt, which a resume then reads.
    checkpoint_image(finished).write_file(checkpoint_path(opt_.run_dir), previous_checkpoint_path(opt_.run_dir));
  }

  [[nodiscard]] CheckpointWriter checkpoint_image(bool finished) const {
    CheckpointWriter w;
    w.put_string("experiment/fingerprint", opt_.fingerprint);
    w.put("experiment/seed", opt_.seed);
    w.put("experiment/finished", static_cast<std::int64_t>(finished));
    w.put("experiment/updates", updates_);
    w.put("experiment/env_steps", env_steps_);
    w.put("experiment/gradient_evaluations", gradient_evaluations_);
    w.put("experiment/next_eval", next_eval_);
    w.put("experiment/wall_seconds", wall());
    w.put("experiment/last_win_rate", last_win_);
    w.put("experiment/last_return", last_return_);
    w.put("experiment/acc_updates", acc_updates_);
    w.put("experiment/acc_episodes", acc_episodes_);
    w.put("experiment/acc_return", acc_return_);
    w.put("experiment/acc_levels", acc_levels_);
    w.put("experiment/acc_level_counts", acc_level_counts_);
    if (!metrics_.empty()) {
      w.put("experiment/metric_totals", metric_totals_);
      w.put("experiment/acc_metrics", acc_metrics_);
      w.put("experiment/acc_metric_counts", acc_metric_counts_);
    }
    w.put("metrics/num_columns", static_cast<std::int64_t>(table_.columns().size()));
    std::vector<double> flat;
    for (const auto& r : table_.rows()) flat.insert(flat.end(), r.begin(), r.end());
    w.put("metrics/rows", flat);
    session_.save(w, "session/");
    return w;
  }

  [[nodiscard]] CheckpointBound compute_checkpoint_bound() const {
    if (opt_.max_checkpoint_bytes > 0)
      return {opt_.max_checkpoint_bytes, detail::concat("ExperimentOptions::max_checkpoint_bytes = ",
                                                        opt_.max_checkpoint_bytes)};
    return make_checkpoint_bound(static_cast<double>(checkpoint_image(false).file_size()), session_.checkpoint_growth(),
                                 max_metrics_rows(opt_.total_steps, opt_.eval_every), table_.columns().size(),
                                 session_.recursion_levels());
  }

  // Reads the checkpoint to resume from: the latest, or the previous one with resume_previous
  // or when the latest is missing (a kill between the two renames of save_checkpoint, or a
  // deleted file). Sets resumed_from_.
  [[nodiscard]] CheckpointReader read_resume_checkpoint() {
    const auto latest = checkpoint_path(opt_.run_dir), previous = previous_checkpoint_path(opt_.run_dir);
    std::error_code ec;
    const bool has_latest = std::filesystem::symlink_status(latest, ec).type() != std::filesystem::file_type::not_found;
    const bool has_previous =
        std::filesystem::symlink_status(previous, ec).type() != std::filesystem::file_type::not_found;
    if (opt_.resume_previous) {
      REMARL_CHECK(has_previous, "remarl::Experiment: cannot resume '", opt_.run_dir.string(),
                   "' from its previous checkpoint: there is none at '", previous.string(),
                   "' (a run keeps one once it has written two checkpoints)");
      resumed_from_ = previous;
      return CheckpointReader::read_file(previous, checkpoint_bound().bytes, checkpoint_bound().source);
    }
    REMARL_CHECK(has_latest || has_previous, "remarl::Experiment: cannot resume '", opt_.run_dir.string(),
                 "': no checkpoint at '", latest.string(), "' nor '", previous.string(),
                 "' (the run was killed before its first checkpoint; delete the directory and start it again)");
    resumed_from_ = has_latest ? latest : previous;
    return CheckpointReader::read_file(resumed_from_, checkpoint_bound().bytes, checkpoint_bound().source);
  }

  // " The previous checkpoint ... is intact: resume from it with --resume-previous", or why not.
  [[nodiscard]] std::string previous_offer() const {
    const auto previous = previous_checkpoint_path(opt_.run_dir);
    if (opt_.resume_previous || resumed_from_ == previous) return "";
    try {
      const CheckpointReader p = CheckpointReader::read_file(previous, checkpoint_bound().bytes, checkpoint_bound().source);
      return " The previous checkpoint '" + previous.string() + "' (" +
             std::to_string(p.get<std::int64_t>("experiment/updates")) +
             " updates) is intact: resume from it with --resume-previous (ExperimentOptions::resume_previous).";
    } catch (const Error&) {
      return " No intact previous checkpoint exists; start the run again.";
    }
  }

  // Returns true when the checkpoint marks the run complete. A checkpoint that cannot be read,
  // or whose contents fail a check, is a remarl::Error naming the entry; the previous
  // checkpoint is offered when it is intact.
  bool load_checkpoint() {
    try {
      CheckpointReader r = read_resume_checkpoint();
      return load_from(r);
    } catch (const Error& e) {
      const std::string what = e.what(), file = resumed_from_.string();
      detail::fail(what, file.empty() || what.find(file) != std::string::npos ? "" : " (in '" + file + "')", ".",
                   previous_offer());
    }
  }

  bool load_from(const CheckpointReader& r) {
    const std::string path = resumed_from_.string();
    const std::string fp = r.get_string("experiment/fingerprint");
    if (fp != opt_.fingerprint) {
      const std::string diff = opt_.fingerprint_diff ? opt_.fingerprint_diff(fp, opt_.fingerprint) : std::string();
      detail::fail("remarl::Experiment: checkpoint '", path, "' was written with other settings (",
                   diff.empty() ? fp + " vs " + opt_.fingerprint : diff, "); resume with the run's own config.json");
    }
    REMARL_CHECK(r.get<std::uint64_t>("experiment/seed") == opt_.seed, "remarl::Experiment: checkpoint '", path,
                 "' belongs to seed ", r.get<std::uint64_t>("experiment/seed"), " vs ", opt_.seed);
    const auto finished = r.get<std::int64_t>("experiment/finished");
    updates_ = r.get<std::int64_t>("experiment/updates");
    env_steps_ = r.get<std::int64_t>("experiment/env_steps");
    gradient_evaluations_ = r.get<std::int64_t>("experiment/gradient_evaluations");
    next_eval_ = r.get<std::int64_t>("experiment/next_eval");
    wall_offset_ = r.get<double>("experiment/wall_seconds");
    last_win_ = r.get<double>("experiment/last_win_rate");
    last_return_ = r.get<double>("experiment/last_return");
    acc_updates_ = r.get<std::int64_t>("experiment/acc_updates");
    acc_episodes_ = r.get<std::int64_t>("experiment/acc_episodes");
    REMARL_CHECK(r.has("experiment/acc_return"), "remarl::Experiment: checkpoint '", path,
                 "' has no 'experiment/acc_return' (it was written by a remarl-train older than the "
                 "learner-named metrics; finish that run with the build that started it)");
    acc_return_ = r.get<double>("experiment/acc_return");
    acc_levels_ = r.get_vector<double>("experiment/acc_levels");
    REMARL_CHECK(r.has("experiment/acc_level_counts"), "remarl::Experiment: checkpoint '", path,
                 "' has no 'experiment/acc_level_counts' (it was written by an older remarl-train; finish that "
                 "run with the build that started it)");
    acc_level_counts_ = r.get_vector<double>("experiment/acc_level_counts");
    if (!metrics_.empty()) {
      metric_totals_ = r.get_vector<double>("experiment/metric_totals");
      acc_metrics_ = r.get_vector<double>("experiment/acc_metrics");
      acc_metric_counts_ = r.get_vector<double>("experiment/acc_metric_counts");
      REMARL_CHECK(metric_totals_.size() == metrics_.size() && acc_metrics_.size() == metrics_.size() &&
                       acc_metric_counts_.size() == metrics_.size(),
                   "remarl::Experiment: checkpoint '", path, "' has ", metric_totals_.size(),
                   " session metrics vs ", metrics_.size());
    }
    const auto ncol = r.get<std::int64_t>("metrics/num_columns");
    REMARL_CHECK(ncol == static_cast<std::int64_t>(table_.columns().size()), "remarl::Experiment: checkpoint '", path,
                 "' entry 'metrics/num_columns' is ", ncol, ", expected ", table_.columns().size(), " metrics columns");
    const auto flat = r.get_vector<double>("metrics/rows");
    const auto cols = static_cast<std::size_t>(ncol);
    REMARL_CHECK(flat.size() % cols == 0, "remarl::Experiment: checkpoint '", path,
                 "' has a partial metrics row");
    check_loaded_counters(finished, flat, cols);
    for (std::size_t i = 0; i < flat.size(); i += cols)
      table_.add_row(std::vector<double>(flat.begin() + static_cast<std::ptrdiff_t>(i),
                                         flat.begin() + static_cast<std::ptrdiff_t>(i + cols)));
    session_.load(r, "session/");
    session_.check_loaded(updates_, env_steps_);
    const std::vector<std::string> unread = r.unread_keys();
    REMARL_CHECK(unread.empty(), "remarl::Experiment: checkpoint '", path, "' holds ", unread.size(),
                 " entries this run does not read, the first '", unread.empty() ? "" : unread.front(),
                 "' (a section its settings do not write, e.g. a replay buffer with checkpoint_buffer false)");
    return finished != 0;
  }

  // The Experiment's counters of a loaded checkpoint against each other and the run's budget
  // (ExperimentOptions), and the stored metrics rows against the evaluations they record.
  void check_loaded_counters(std::int64_t finished, const std::vector<double>& flat, std::size_t cols) const {
    const std::string where = "remarl::Experiment: checkpoint '" + resumed_from_.string() + "'";
    const std::string k = "experiment/";
    check_entry_flag(where, k + "finished", finished);
    check_entry_range(where, k + "updates", updates_, 0, kMaxLoadedCounter);
    // Every update collects at least one env step; an unfinished run is below its budget (the
    // loop would not have stopped otherwise), a finished one reached it.
    if (finished != 0)
      check_entry_range(where, k + "env_steps", env_steps_, std::max(updates_, opt_.total_steps), kMaxLoadedCounter,
                        "a finished run reached total_steps, at least one step per update");
    else
      check_entry_range(where, k + "env_steps", env_steps_, updates_, opt_.total_steps - 1,
                        "an unfinished run is below total_steps, at least one step per update");
    check_entry_range(where, k + "gradient_evaluations", gradient_evaluations_, 0, kMaxLoadedCounter);
    const std::int64_t next = (env_steps_ / opt_.eval_every + 1) * opt_.eval_every;
    check_entry_range(where, k + "next_eval", next_eval_, next, next,
                      "the first multiple of eval_every above env_steps");
    check_entry_real(where, k + "wall_seconds", wall_offset_, 0.0, 1e12);
    if (!std::isnan(last_win_)) check_entry_real(where, k + "last_win_rate", last_win_, 0.0, 1.0);
    if (!std::isnan(last_return_)) check_entry_real(where, k + "last_return", last_return_, -1e300, 1e300);
    check_entry_range(where, k + "acc_updates", acc_updates_, 0, updates_, "updates since the last evaluation");
    check_entry_range(where, k + "acc_episodes", acc_episodes_, 0, kMaxLoadedCounter);
    check_entry_real(where, k + "acc_return", acc_return_, -1e300, 1e300);
    const auto levels = static_cast<std::size_t>(session_.recursion_levels());
    REMARL_CHECK(acc_levels_.size() == levels && acc_level_counts_.size() == levels, where, " entries '", k,
                 "acc_levels' and '", k, "acc_level_counts' hold ", acc_levels_.size(), " and ",
                 acc_level_counts_.size(), " values, expected ", levels, " (one per recursion level)");
    auto check_counts = [&](const std::vector<double>& counts, const char* name) {
      for (std::size_t i = 0; i < counts.size(); ++i)
        REMARL_CHECK(counts[i] >= 0 && counts[i] <= static_cast<double>(acc_updates_) && counts[i] == std::floor(counts[i]),
                     where, " entry '", k, name, "' element ", i, " is ", counts[i], ", expected a whole number in 0..",
                     acc_updates_, " (acc_updates)");
    };
    check_counts(acc_level_counts_, "acc_level_counts");
    check_counts(acc_metric_counts_, "acc_metric_counts");
    for (std::size_t i = 0; i < levels; ++i)
      check_entry_real(where, k + "acc_levels", acc_levels_[i], -1e300, 1e300);
    // One row per evaluation: the first at 0 steps, then at strictly increasing env steps, the
    // last one the evaluation that set next_eval.
    const std::size_t rows = flat.size() / cols;
    REMARL_CHECK(rows >= 1 && rows <= static_cast<std::size_t>(updates_) + 1, where, " entry 'metrics/rows' holds ",
                 rows, " rows, expected 1..updates + 1 = ", updates_ + 1,
                 " (one per evaluation, the first at 0 env steps)");
    for (std::size_t i = 0; i < rows; ++i) {
      const double steps = flat[i * cols];
      const double lo = i == 0 ? 0.0 : flat[(i - 1) * cols] + 1;
      const double hi = i == 0 ? 0.0 : static_cast<double>(env_steps_);
      REMARL_CHECK(steps >= lo && steps <= hi, where, " entry 'metrics/rows' row ", i, " is at ", steps,
                   " env steps, expected ", lo, "..", hi, " (evaluations at 0, then at increasing steps up to env_steps)");
    }
    const double last = flat[(rows - 1) * cols];
    REMARL_CHECK(last >= static_cast<double>(next_eval_ - opt_.eval_every), where, " entry 'metrics/rows' ends at ",
                 last, " env steps, expected >= ", next_eval_ - opt_.eval_every,
                 " (the evaluation that set next_eval): rows are missing");
  }

  TrainingSession& session_;
  ExperimentOptions opt_;
  MetricsTable table_;
  Callback progress_;
  std::chrono::steady_clock::time_point start_;
  double wall_offset_ = 0.0;
  std::int64_t updates_ = 0, env_steps_ = 0, gradient_evaluations_ = 0, next_eval_ = 0;
  double last_win_ = std::numeric_limits<double>::quiet_NaN();
  double last_return_ = std::numeric_limits<double>::quiet_NaN();
  std::int64_t acc_updates_ = 0, acc_episodes_ = 0;
  double acc_return_ = 0;
  std::vector<double> acc_levels_, acc_level_counts_;  // sums and counts of non-NaN level steps
  std::vector<MetricSpec> metrics_;                 // the session's own metrics
  std::vector<std::size_t> order_;                  // their file order (metric_order)
  std::vector<double> metric_totals_, acc_metrics_, acc_metric_counts_;  // run totals (kTotal), sums since the last evaluation
  std::filesystem::path resumed_from_;
  mutable CheckpointBound bound_;  // checkpoint_bound, once computed
  bool stopped_ = false;
};

}  // namespace remarl

#endif  // REMARL_TRAIN_EXPERIMENT_HPP
