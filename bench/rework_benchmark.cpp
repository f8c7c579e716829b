// The paper's Table I trial (section V), in C++: the left arm at a pose in front of it (tool at half its home
// height), the right arm reworked from home to a configuration close to it. Static: the left arm parked there;
// moving: the left arm still travelling there. Every planner with each sampler (uniform, and the paper's influential
// joints). One JSON line a run, for bench/rework_benchmark.
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <thread>

#include "multi_arm_planner/rework/rework.h"

using namespace multi_arm_planner::core;

namespace {

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd q(v.size());
  int i = 0;
  for (double x : v) q[i++] = x;
  return q;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: rework_benchmark_cpp URDF CONFIG RUNS [budget]\n");
    return 2;
  }
  const int runs = std::atoi(argv[3]);
  const double budget = argc > 4 ? std::atof(argv[4]) : 1.0;
  auto model = CellModel::loadFiles(argv[1], argv[2]);
  CollisionScene scene(model, makeFclBackend());
  const Eigen::VectorXd home = vec({0, -M_PI / 2, 0, 0, 0, 0});
  const Eigen::VectorXd left_in_front = vec({1.2200879940265312, -1.7896381958558527, 1.6986844222984625,
                                             0.09095377355738998, 1.2200879940265308, -1.5707963267948961});
  const Eigen::VectorXd right_goal = vec({-0.654, -1.828, -1.761, 0.448, 0.654, 1.571});

  for (const char* variant : {"static", "moving"}) {
    StateChecker checker(scene);
    double t_from = 0.0;
    if (std::string(variant) == "static") {
      checker.setParked(0, left_in_front.data());
    } else {
      checker.setTrajectory(0, timeParameterize({home, left_in_front}, model->arms()[0].limits(), 0.0));
      t_from = 0.3;  // the left arm is a fifth of the way there
    }
    ReworkRequest req;
    req.arm = 1;
    req.from = home;
    req.to = right_goal;
    req.t_from = t_from;
    req.budget = budget;
    for (const char* sampler : {"uniform", "influential"}) {
      req.sampler = parseReworkSampler(sampler);
      for (const char* name : {"rrt", "rrt_star", "birrt", "birrt_star", "birrt_parallel2"}) {
        const bool parallel = std::string(name) == "birrt_parallel2";
        req.planner = parseReworkPlanner(parallel ? "birrt" : name);
        for (int run = 0; run < runs; ++run) {
          const auto t0 = std::chrono::steady_clock::now();
          bool ok = false;
          ReworkSearch search = ReworkSearch::None;
          if (!parallel) {
            const ReworkResult r = rework(checker, req);
            ok = r.success;
            search = r.search;
          } else {
            // The paper's open question: two trees' worth of search on two cores. Two independent planners race,
            // each with its own checker; the first solution stops the other.
            std::atomic<bool> done{false};
            std::atomic<int> solved{0};
            std::atomic<ReworkSearch> winner{ReworkSearch::None};
            auto race = [&](const StateChecker& c) {
              ReworkRequest r = req;
              r.stop = &done;
              const ReworkResult res = rework(c, r);
              if (res.success) {
                if (solved.fetch_add(1) == 0) winner.store(res.search);
                done.store(true);
              }
            };
            auto other = checker.clone();
            std::thread worker(race, std::cref(*other));
            race(checker);
            worker.join();
            ok = solved.load() > 0;
            search = winner.load();
          }
          const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
          std::printf("{\"variant\": \"%s\", \"sampler\": \"%s\", \"planner\": \"%s\", \"run\": %d, \"success\": %s, "
                      "\"ms\": %.4f, \"search\": \"%s\"}\n", variant, sampler, name, run, ok ? "true" : "false", ms,
                      reworkSearchName(search));
          std::fflush(stdout);
        }
      }
    }
  }
  return 0;
}
