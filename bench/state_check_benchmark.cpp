// The paper's section V benchmark, in-process C++: check every state of a CSV file (12 floats a line, left arm
// then right arm) with one backend, single thread. Prints one JSON object a backend for bench/state_check_benchmark.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "multi_arm_planner/cell_model.h"
#include "multi_arm_planner/collision_scene.h"

namespace {

std::vector<double> readStates(const std::string& path, std::size_t dof) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::vector<double> states;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::stringstream ss(line);
    std::string cell;
    std::size_t n = 0;
    while (std::getline(ss, cell, ',')) {
      states.push_back(std::stod(cell));
      ++n;
    }
    if (n != dof) throw std::runtime_error("a state line has " + std::to_string(n) + " values");
  }
  return states;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::cerr << "usage: state_check_benchmark_cpp URDF CONFIG STATES.csv [backend...]\n";
    return 2;
  }
  try {
    using namespace multi_arm_planner::core;
    auto model = CellModel::loadFiles(argv[1], argv[2]);
    const std::vector<double> states = readStates(argv[3], model->numJoints());
    const std::size_t count = states.size() / model->numJoints();
    std::vector<std::string> backends;
    for (int i = 4; i < argc; ++i) backends.push_back(argv[i]);
    if (backends.empty()) backends = {"fcl", "bullet"};
    for (const auto& name : backends) {
      CollisionScene scene(model, makeBackend(name));
      std::vector<std::uint8_t> valid(count);
      scene.checkMany(states.data(), std::min<std::size_t>(count, 1000), valid.data());  // warm caches
      const auto t0 = std::chrono::steady_clock::now();
      scene.checkMany(states.data(), count, valid.data());
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::size_t n_valid = 0;
      for (auto v : valid) n_valid += v;
      std::printf("{\"backend\": \"%s\", \"states\": %zu, \"seconds\": %.6f, \"valid\": %zu}\n", name.c_str(), count,
                  seconds, n_valid);
    }
  } catch (const std::exception& e) {
    std::cerr << "state_check_benchmark_cpp: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
