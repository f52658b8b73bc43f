// meetup — plain vs recursive simultaneous gradient ascent on the Meet-up game (paper §6.2, app. B).
// SPDX-License-Identifier: MIT
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "remarl/envs/meetup_re.hpp"

namespace {

using remarl::envs::MeetUp;
using remarl::envs::MeetUpDynamicGa;
using remarl::envs::MeetUpLearnerConfig;
using Vector2 = Eigen::Vector2d;

struct Options {
  int k = 1;
  int steps = 20;
  double lr = 1.0;
  double momentum = 0.0;
  bool sequential = false;
  double theta1 = -1.0;
  double theta2 = 0.5;
  bool csv = false;
  bool trace_levels = false;
  int max_k = 5;
  std::string out = "meetup-out";
  std::string plot_script = std::string(REMARL_SOURCE_DIR) + "/tools/plot.py";
  std::string python;
  bool no_plot = false;
};

struct Row {
  int step;
  Vector2 theta;
  double j1, j2, ne;
};

MeetUpLearnerConfig config_of(const Options& o) {
  return {.lr1 = o.lr, .lr2 = o.lr, .momentum = o.momentum, .sequential = o.sequential};
}

// T steps of k-level recursive gradient ascent from the start; T + 1 rows (row 0 is the start).
std::vector<Row> trajectory(const MeetUp& game, const Options& o, int k) {
  MeetUpDynamicGa ga(k, game, Vector2(o.theta1, o.theta2), config_of(o));
  std::vector<Row> rows;
  for (int t = 0; t <= o.steps; ++t) {
    if (t > 0) ga.update();
    const Vector2& th = ga.policies();
    rows.push_back({t, th, game.objective(0, th), game.objective(1, th), game.ne_distance(th)});
  }
  return rows;
}

// Levels 0..k of ONE update step from `theta` (the paper's Figure 6): theta^(0..k).
std::vector<Vector2> level_trace(const MeetUp& game, const Options& o, const Vector2& theta, int k) {
  std::vector<Vector2> out{theta};
  for (int level = 1; level <= k; ++level) {
    MeetUpDynamicGa ga(level, game, theta, config_of(o));
    ga.update();
    out.push_back(ga.policies());
  }
  return out;
}

int first_below(const std::vector<Row>& rows, double tol) {
  for (const Row& r : rows)
    if (r.ne < tol) return r.step;
  return -1;
}

std::vector<std::vector<Row>> write_outputs(const MeetUp& game, const Options& o,
                                            const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir);
  std::vector<std::vector<Row>> runs;
  for (int k = 1; k <= o.max_k; ++k) runs.push_back(trajectory(game, o, k));

  const Vector2 ne = game.nash_equilibrium();
  std::printf("Meet-up (paper appendix B): starts (0,0) and (3,2), Nash equilibrium theta* = (%.6f, %.6f)\n",
              ne(0), ne(1));
  std::printf(
      "simultaneous gradient ascent, eta = %g, momentum = %g, start theta = (%g, %g) "
      "[ne_distance %.4f], T = %d steps\n\n",
      o.lr, o.momentum, o.theta1, o.theta2, runs[0][0].ne, o.steps);
  std::printf("  k   steps to ne_distance < 1e-3   ne_distance after %3d steps   J1+J2 after %d steps\n",
              o.steps, o.steps);
  for (int k = 1; k <= o.max_k; ++k) {
    const auto& r = runs[static_cast<std::size_t>(k - 1)];
    const int hit = first_below(r, 1e-3);
    const std::string hit_s = hit < 0 ? "not within T" : std::to_string(hit);
    std::printf("  %d   %-28s  %-26.3e  %.3e%s\n", k, hit_s.c_str(), r.back().ne, r.back().j1 + r.back().j2,
                k == 1 ? "   (plain)" : "");
  }

  std::ofstream traj(dir / "trajectories.csv");
  traj.precision(17);
  traj << "k,step,theta1,theta2,j1,j2,ne_distance\n";
  double lo1 = 1e300, hi1 = -1e300, lo2 = 1e300, hi2 = -1e300;
  for (int k = 1; k <= o.max_k; ++k)
    for (const Row& r : runs[static_cast<std::size_t>(k - 1)]) {
      traj << k << ',' << r.step << ',' << r.theta(0) << ',' << r.theta(1) << ',' << r.j1 << ',' << r.j2
           << ',' << r.ne << '\n';
      lo1 = std::min(lo1, r.theta(0)), hi1 = std::max(hi1, r.theta(0));
      lo2 = std::min(lo2, r.theta(1)), hi2 = std::max(hi2, r.theta(1));
    }

  // Figure 6: one update step, levels 0..10, from the start and from 0.3 rad off the equilibrium
  // along both eigen-directions of the game Jacobian (both agents shifted to the same side of
  // the line between them, where levels converge monotonically; and rotated, where they alternate).
  std::ofstream lv(dir / "levels.csv");
  lv.precision(17);
  lv << "case,level,theta1,theta2,ne_distance\n";
  const std::pair<const char*, Vector2> cases[] = {{"start", Vector2(o.theta1, o.theta2)},
                                                   {"near_shifted", ne + Vector2(0.3, -0.3)},
                                                   {"near_rotated", ne + Vector2(0.3, 0.3)}};
  for (const auto& [name, th] : cases) {
    const auto tr = level_trace(game, o, th, 10);
    for (std::size_t l = 0; l < tr.size(); ++l)
      lv << name << ',' << l << ',' << tr[l](0) << ',' << tr[l](1) << ',' << game.ne_distance(tr[l]) << '\n';
  }

  // Contour of J1 + J2 over the trajectories' bounding box (padded), 121 x 121.
  const double pad1 = std::max(0.5, 0.25 * (hi1 - lo1)), pad2 = std::max(0.5, 0.25 * (hi2 - lo2));
  lo1 -= pad1, hi1 += pad1, lo2 -= pad2, hi2 += pad2;
  std::ofstream grid(dir / "contour.csv");
  grid.precision(9);
  grid << "theta1,theta2,j\n";
  constexpr int kN = 121;
  for (int a = 0; a < kN; ++a)
    for (int b = 0; b < kN; ++b) {
      const Vector2 th(lo1 + (hi1 - lo1) * a / (kN - 1), lo2 + (hi2 - lo2) * b / (kN - 1));
      grid << th(0) << ',' << th(1) << ',' << game.team_objective(th) << '\n';
    }
  // The three update schemes from the same start (docs/recursion.md#schemes): simultaneous
  // (Jacobi, k = 1), sequential (Gauss-Seidel, HAPPO's), recursive k = 2, and recursion iterated
  // to its fixed point each step (GSPPM, eq. 16; tolerance 1e-12, at most 200 levels).
  std::ofstream schemes(dir / "schemes.csv");
  schemes.precision(17);
  schemes << "scheme,step,theta1,theta2,ne_distance\n";
  const auto emit = [&](const char* name, auto&& step_fn, auto& learner) {
    for (int t = 0; t <= o.steps; ++t) {
      if (t > 0) step_fn();
      const Vector2& th = learner.policies();
      schemes << name << ',' << t << ',' << th(0) << ',' << th(1) << ',' << game.ne_distance(th) << '\n';
    }
  };
  for (const bool sequential : {false, true}) {
    Options so = o;
    so.sequential = sequential;
    MeetUpDynamicGa ga(1, game, Vector2(o.theta1, o.theta2), config_of(so));
    emit(sequential ? "sequential" : "simultaneous", [&] { ga.update(); }, ga);
  }
  {
    Options so = o;
    so.sequential = false;
    MeetUpDynamicGa ga(2, game, Vector2(o.theta1, o.theta2), config_of(so));
    emit("recursive_k2", [&] { ga.update(); }, ga);
    remarl::envs::MeetUpLearner fp(game, Vector2(o.theta1, o.theta2), config_of(so));
    emit("gsppm", [&] { remarl::gsppm(fp, 1e-12, 200); }, fp);
  }

  std::ofstream meta(dir / "meta.csv");
  meta.precision(17);
  meta << "key,value\nne1," << ne(0) << "\nne2," << ne(1) << "\nlr," << o.lr << "\nmomentum," << o.momentum
       << "\nsteps," << o.steps << "\n";
  return runs;
}

// The first interpreter (--python, python3 on PATH, Debian's /usr/bin/python3) with matplotlib.
std::string find_python(const Options& o) {
  std::vector<std::string> candidates{"python3", "/usr/bin/python3"};
  if (!o.python.empty()) candidates = {o.python};
  for (const auto& py : candidates)
    if (std::system(("\"" + py + "\" -c \"import matplotlib\" > /dev/null 2>&1").c_str()) == 0) return py;
  return {};
}

// Fallback without matplotlib: distance to the equilibrium vs step (log scale) as a plain SVG.
void write_svg(const std::vector<std::vector<Row>>& runs, const std::filesystem::path& file) {
  constexpr double kW = 640, kH = 400, kM = 50, kFloor = 1e-16;
  double top = kFloor;
  int steps = 0;
  for (const auto& r : runs) {
    steps = std::max(steps, r.back().step);
    for (const Row& row : r) top = std::max(top, row.ne);
  }
  const double lo = std::log10(kFloor), hi = std::log10(top);
  std::ofstream svg(file);
  svg << "<svg xmlns='http://www.w3.org/2000/svg' width='" << kW << "' height='" << kH << "'>\n"
      << "<rect width='100%' height='100%' fill='white'/>\n<text x='" << kM
      << "' y='20'>Meet-up: distance to "
      << "the Nash equilibrium vs step (log10 from " << lo << " to " << hi << "), k = 1 (light) .. "
      << runs.size() << " (dark)</text>\n";
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const int shade =
        static_cast<int>(200 - 200.0 * static_cast<double>(k) / std::max<std::size_t>(1, runs.size() - 1));
    svg << "<polyline fill='none' stroke='rgb(" << 255 - shade / 4 << ',' << shade << ',' << shade
        << ")' points='";
    for (const Row& row : runs[k]) {
      const double x = kM + (kW - 2 * kM) * row.step / std::max(1, steps);
      const double y = kH - kM - (kH - 2 * kM) * (std::log10(std::max(row.ne, kFloor)) - lo) / (hi - lo);
      svg << x << ',' << y << ' ';
    }
    svg << "'/>\n";
  }
  svg << "</svg>\n";
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{
      "Meet-up (paper appendix B): simultaneous gradient ascent with k levels of recursive "
      "reasoning. --csv prints one run, --trace-levels the levels of its first step; "
      "otherwise compares k = 1..5 and writes plots into --out."};
  app.add_option("--k", o.k, "levels of recursive reasoning (1 = plain gradient ascent)")
      ->capture_default_str();
  app.add_option("--steps", o.steps, "update steps T")->capture_default_str();
  app.add_option("--lr", o.lr, "learning rate eta of both agents")->capture_default_str();
  app.add_option("--momentum", o.momentum, "heavy-ball momentum beta in [0, 1)")->capture_default_str();
  app.add_flag("--sequential", o.sequential,
               "sequential (Gauss-Seidel) steps: agent 2 responds to agent 1's new angle (HAPPO's scheme); "
               "docs/recursion.md#schemes");
  app.add_option("--theta1", o.theta1, "start angle of agent 1 (radians)")->capture_default_str();
  app.add_option("--theta2", o.theta2, "start angle of agent 2 (radians)")->capture_default_str();
  auto* csv = app.add_flag("--csv", o.csv, "print step,theta1,theta2,j1,j2,ne_distance for steps 0..T");
  app.add_flag("--trace-levels", o.trace_levels,
               "print level,theta1,theta2,ne_distance for levels 0..K "
               "of the first update step (Figure 6)")
      ->excludes(csv);
  app.add_option("--max-k", o.max_k, "summary/plots: compare k = 1..max-k")->capture_default_str();
  app.add_option("--out", o.out, "summary/plots: output directory")->capture_default_str();
  app.add_option("--plot-script", o.plot_script, "summary/plots: path of tools/plot.py")
      ->capture_default_str();
  app.add_option("--python", o.python,
                 "summary/plots: python interpreter with matplotlib "
                 "(default: python3, else /usr/bin/python3)");
  app.add_flag("--no-plot", o.no_plot, "summary/plots: write the CSV files but do not run the plot script");
  CLI11_PARSE(app, argc, argv);

  try {
    REMARL_CHECK(o.steps >= 0, "meetup: --steps must be >= 0 (", o.steps, " vs >= 0)");
    REMARL_CHECK(o.max_k >= 1, "meetup: --max-k must be >= 1 (", o.max_k, " vs >= 1)");
    const MeetUp game;
    if (o.csv) {
      MeetUpDynamicGa ga(o.k, game, Vector2(o.theta1, o.theta2), config_of(o));
      std::printf("step,theta1,theta2,j1,j2,ne_distance\n");
      for (int t = 0; t <= o.steps; ++t) {
        if (t > 0) ga.update();
        const Vector2& th = ga.policies();
        std::printf("%d,%.17g,%.17g,%.17g,%.17g,%.17g\n", t, th(0), th(1), game.objective(0, th),
                    game.objective(1, th), game.ne_distance(th));
      }
      return 0;
    }
    if (o.trace_levels) {
      REMARL_CHECK(o.k >= 1, "meetup: --k must be >= 1 (", o.k, " vs >= 1)");
      std::printf("level,theta1,theta2,ne_distance\n");
      const auto tr = level_trace(game, o, Vector2(o.theta1, o.theta2), o.k);
      for (std::size_t l = 0; l < tr.size(); ++l)
        std::printf("%zu,%.17g,%.17g,%.17g\n", l, tr[l](0), tr[l](1), game.ne_distance(tr[l]));
      return 0;
    }
    MeetUpDynamicGa check(o.k, game, Vector2(o.theta1, o.theta2), config_of(o));  // validates the settings
    const auto runs = write_outputs(game, o, o.out);
    if (o.no_plot) return 0;
    std::fflush(stdout);  // the summary before the plot script's own output
    const std::string py = find_python(o);
    const std::string cmd = "\"" + py + "\" \"" + o.plot_script + "\" meetup \"" + o.out + "\"";
    if (py.empty() || std::system(cmd.c_str()) != 0) {
      write_svg(runs, std::filesystem::path(o.out) / "ne_distance.svg");
      std::fprintf(stderr,
                   "\nmeetup: could not draw the PNG plots (%s). Wrote %s/ne_distance.svg instead; "
                   "the data are in %s/*.csv. To draw the PNGs: apt-get install python3-matplotlib, then\n"
                   "  python3 %s meetup %s\n",
                   py.empty() ? "no python3 with matplotlib found" : "tools/plot.py failed", o.out.c_str(),
                   o.out.c_str(), o.plot_script.c_str(), o.out.c_str());
      return 0;
    }
    std::printf(
        "\nplots: %s/fig7b_trajectories.png (Figure 7b), %s/fig6_levels.png (Figure 6), "
        "%s/ne_distance.png (recursive vs plain)\n",
        o.out.c_str(), o.out.c_str(), o.out.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "meetup: %s\n", e.what());
    return 1;
  }
  return 0;
}
