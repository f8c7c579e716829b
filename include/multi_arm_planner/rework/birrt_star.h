#pragma once
/// \file Bidirectional RRT* for state spaces with a directed motion validator (e.g. spaces that include absolute
/// time, where a motion is only valid forward in time). Two trees: the start tree grows forward from the start
/// states, the goal tree grows backward from sampled goal states; each insertion does RRT*'s ChooseParent and
/// Rewire (Karaman & Frazzoli 2011) within its tree, and each new node tries an RRT-Connect greedy connection
/// (Kuffner & LaValle 2000) to the nearest node of the other tree. Returns at the first connection.

#include <cstddef>
#include <memory>
#include <vector>

#include <ompl/base/Cost.h>
#include <ompl/base/OptimizationObjective.h>
#include <ompl/base/Planner.h>
#include <ompl/base/StateSampler.h>
#include <ompl/datastructures/NearestNeighbors.h>

namespace multi_arm_planner::core {

/// \brief Bidirectional RRT* that never assumes checkMotion(a, b) == checkMotion(b, a): every edge is checked in
/// the direction it will be executed (start tree parent -> child, goal tree child -> parent, connection start-tree
/// node -> goal-tree node). Requires an ompl::base::GoalSampleableRegion goal. Not thread safe.
class BiRRTstar : public ompl::base::Planner {
 public:
  /// \brief Declares the "range" and "rewire_factor" parameters; the range is configured in setup() if unset.
  explicit BiRRTstar(const ompl::base::SpaceInformationPtr& si);
  ~BiRRTstar() override;

  /// \brief Configures the range, the nearest-neighbour structures and the optimization objective (the problem
  /// definition's, else path length); completes on the first solve() if no problem definition is set yet.
  void setup() override;
  /// \brief Grows both trees until they connect (EXACT_SOLUTION, path added to the problem definition) or ptc
  /// fires (TIMEOUT). Continues from the existing trees when called again without clear().
  ompl::base::PlannerStatus solve(const ompl::base::PlannerTerminationCondition& ptc) override;
  // Overriding solve(ptc) would hide the base class's solve(seconds) and solve(fn, interval) convenience overloads.
  using ompl::base::Planner::solve;
  /// \brief Frees both trees and forgets the start and goal states seen; settings are kept.
  void clear() override;
  /// \brief Start-tree vertices tagged 1, goal-tree vertices tagged 2; every edge points forward in execution
  /// order (checkMotion(source, target) held), weighted with its cost; includes the last connection edge.
  void getPlannerData(ompl::base::PlannerData& data) const override;

  /// \brief Maximum length (space distance) of one tree edge; 0 lets setup() pick it from the space extent.
  void setRange(double range) { range_ = range; }
  /// \brief Maximum length of one tree edge.
  double getRange() const { return range_; }
  /// \brief Scales the k-RRT* neighbour count k = rewire_factor * e * (1 + 1/d) * log(n); >= 1 keeps optimality.
  void setRewireFactor(double factor) { rewire_factor_ = factor; }
  /// \brief Scale of the k-RRT* neighbour count.
  double getRewireFactor() const { return rewire_factor_; }

 private:
  struct Node {
    ompl::base::State* state = nullptr;
    Node* parent = nullptr;  ///< nullptr for a root (start state or goal sample).
    std::vector<Node*> children;
    ompl::base::Cost cost;           ///< start tree: cost-from-start; goal tree: cost-to-goal.
    ompl::base::Cost incoming_cost;  ///< cost of the edge to the parent, taken in execution direction.
  };

  /// One tree. Edges are executed parent -> child when forward, child -> parent otherwise.
  struct Tree {
    bool forward = true;
    std::unique_ptr<ompl::NearestNeighbors<Node*>> nn;
    std::vector<std::unique_ptr<Node>> nodes;  ///< owns every node; states are freed by freeTree().
  };

  void freeTree(Tree& tree);
  // Edge between a tree parent and its child, in the direction the tree executes it.
  bool edgeValid(const Tree& tree, const ompl::base::State* parent, const ompl::base::State* child) const;
  ompl::base::Cost edgeCost(const Tree& tree, const ompl::base::State* parent, const ompl::base::State* child) const;
  std::vector<Node*> nearNodes(const Tree& tree, const ompl::base::State* state) const;
  Node* addNode(Tree& tree, const ompl::base::State* state, Node* parent, ompl::base::Cost incoming_cost);
  void addRoot(Tree& tree, const ompl::base::State* state);
  // ChooseParent + Rewire; `nominal` (the node `state` was steered from) is always a parent candidate.
  Node* insert(Tree& tree, const ompl::base::State* state, Node* nominal);
  void rewire(Tree& tree, Node* node, const std::vector<Node*>& near);
  void reparent(Node* child, Node* parent, ompl::base::Cost incoming_cost);
  Node* extend(Tree& tree, const ompl::base::State* sample);
  bool connect(Tree& tree, Node* from, const Tree& other, const ompl::base::PlannerTerminationCondition& ptc);
  void addSolution(const Node* start_side, const Node* goal_side);

  double range_ = 0.0;
  double rewire_factor_ = 1.1;
  Tree start_tree_;
  Tree goal_tree_;
  ompl::base::StateSamplerPtr sampler_;
  ompl::base::OptimizationObjectivePtr objective_;
  std::size_t goal_extensions_ = 0;  ///< goal-tree extension attempts since clear(), paces goal sampling.
  const Node* connection_start_ = nullptr;  ///< last connection edge, for getPlannerData().
  const Node* connection_goal_ = nullptr;
};

}  // namespace multi_arm_planner::core
