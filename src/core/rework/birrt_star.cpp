#include "multi_arm_planner/rework/birrt_star.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <boost/math/constants/constants.hpp>
#include <ompl/base/ScopedState.h>
#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/datastructures/NearestNeighborsGNATNoThreadSafety.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/tools/config/SelfConfig.h>
#include <ompl/util/Console.h>

namespace multi_arm_planner::core {

namespace ob = ompl::base;

BiRRTstar::BiRRTstar(const ob::SpaceInformationPtr& si) : ob::Planner(si, "BiRRTstar") {
  specs_.recognizedGoal = ob::GOAL_SAMPLEABLE_REGION;
  specs_.directed = true;
  start_tree_.forward = true;
  goal_tree_.forward = false;
  declareParam<double>("range", this, &BiRRTstar::setRange, &BiRRTstar::getRange, "0.:1.:10000.");
  declareParam<double>("rewire_factor", this, &BiRRTstar::setRewireFactor, &BiRRTstar::getRewireFactor,
                       "1.0:0.01:2.0");
}

BiRRTstar::~BiRRTstar() {
  freeTree(start_tree_);
  freeTree(goal_tree_);
}

void BiRRTstar::setup() {
  ob::Planner::setup();
  ompl::tools::SelfConfig self_config(si_, getName());
  self_config.configurePlannerRange(range_);
  for (Tree* tree : {&start_tree_, &goal_tree_}) {
    if (tree->nn) continue;
    tree->nn = std::make_unique<ompl::NearestNeighborsGNATNoThreadSafety<Node*>>();
    tree->nn->setDistanceFunction([this](const Node* a, const Node* b) { return si_->distance(a->state, b->state); });
  }
  if (!pdef_) {
    // Same convention as OMPL's planners: checkValidity() calls setup() again once a problem definition is set.
    OMPL_INFORM("%s: problem definition is not set, deferring setup completion", getName().c_str());
    setup_ = false;
    return;
  }
  objective_ = pdef_->hasOptimizationObjective() ? pdef_->getOptimizationObjective()
                                                 : std::make_shared<ob::PathLengthOptimizationObjective>(si_);
}

void BiRRTstar::clear() {
  ob::Planner::clear();
  freeTree(start_tree_);
  freeTree(goal_tree_);
  sampler_.reset();
  connection_start_ = connection_goal_ = nullptr;
  goal_extensions_ = 0;
}

void BiRRTstar::freeTree(Tree& tree) {
  for (const auto& node : tree.nodes) si_->freeState(node->state);
  tree.nodes.clear();
  if (tree.nn) tree.nn->clear();
}

bool BiRRTstar::edgeValid(const Tree& tree, const ob::State* parent, const ob::State* child) const {
  return tree.forward ? si_->checkMotion(parent, child) : si_->checkMotion(child, parent);
}

ob::Cost BiRRTstar::edgeCost(const Tree& tree, const ob::State* parent, const ob::State* child) const {
  return tree.forward ? objective_->motionCost(parent, child) : objective_->motionCost(child, parent);
}

std::vector<BiRRTstar::Node*> BiRRTstar::nearNodes(const Tree& tree, const ob::State* state) const {
  // k-RRT*: k = rewire_factor * e * (1 + 1/d) * log(n), n counting the node about to be added.
  const double d = si_->getStateDimension();
  const double n = static_cast<double>(tree.nn->size() + 1);
  const auto k = static_cast<std::size_t>(
      std::ceil(rewire_factor_ * boost::math::constants::e<double>() * (1.0 + 1.0 / d) * std::log(n)));
  Node query;
  query.state = const_cast<ob::State*>(state);  // only read by the distance function
  std::vector<Node*> near;
  tree.nn->nearestK(&query, k, near);
  return near;
}

BiRRTstar::Node* BiRRTstar::addNode(Tree& tree, const ob::State* state, Node* parent, ob::Cost incoming_cost) {
  auto node = std::make_unique<Node>();
  node->state = si_->cloneState(state);
  node->parent = parent;
  node->incoming_cost = incoming_cost;
  node->cost = parent ? objective_->combineCosts(parent->cost, incoming_cost) : objective_->identityCost();
  if (parent) parent->children.push_back(node.get());
  Node* raw = node.get();
  tree.nodes.push_back(std::move(node));
  tree.nn->add(raw);
  return raw;
}

void BiRRTstar::addRoot(Tree& tree, const ob::State* state) {
  const std::vector<Node*> near = nearNodes(tree, state);
  // A goal sampled at another time can shorten existing goal-tree branches, so a root rewires like any node.
  rewire(tree, addNode(tree, state, nullptr, objective_->identityCost()), near);
}

BiRRTstar::Node* BiRRTstar::insert(Tree& tree, const ob::State* state, Node* nominal) {
  // Motion validators may assume the first endpoint valid (DiscreteMotionValidator does); in the goal tree the new
  // state is that first endpoint, so check it here for both trees.
  if (!si_->isValid(state)) return nullptr;
  std::vector<Node*> near = nearNodes(tree, state);
  if (std::find(near.begin(), near.end(), nominal) == near.end()) near.push_back(nominal);

  struct Candidate {
    Node* node;
    ob::Cost incoming;
    ob::Cost total;
  };
  std::vector<Candidate> candidates;
  candidates.reserve(near.size());
  for (Node* n : near) {
    const ob::Cost incoming = edgeCost(tree, n->state, state);
    candidates.push_back({n, incoming, objective_->combineCosts(n->cost, incoming)});
  }
  // ChooseParent lazily: motion checks dominate, so check in order of cost and stop at the first valid edge.
  std::sort(candidates.begin(), candidates.end(), [this](const Candidate& a, const Candidate& b) {
    return objective_->isCostBetterThan(a.total, b.total);
  });
  for (const Candidate& c : candidates) {
    if (!edgeValid(tree, c.node->state, state)) continue;
    Node* node = addNode(tree, state, c.node, c.incoming);
    rewire(tree, node, near);
    return node;
  }
  return nullptr;
}

void BiRRTstar::rewire(Tree& tree, Node* node, const std::vector<Node*>& near) {
  for (Node* n : near) {
    // Roots stay roots; the parent cannot improve through its own child.
    if (n->parent == nullptr || n == node->parent) continue;
    // `node` becomes the parent here, so the edge runs the other way than in ChooseParent: recompute cost and
    // validity rather than reuse them.
    const ob::Cost incoming = edgeCost(tree, node->state, n->state);
    if (!objective_->isCostBetterThan(objective_->combineCosts(node->cost, incoming), n->cost)) continue;
    if (edgeValid(tree, node->state, n->state)) reparent(n, node, incoming);
  }
}

void BiRRTstar::reparent(Node* child, Node* parent, ob::Cost incoming_cost) {
  auto& siblings = child->parent->children;
  siblings.erase(std::find(siblings.begin(), siblings.end(), child));
  child->parent = parent;
  child->incoming_cost = incoming_cost;
  parent->children.push_back(child);
  // Iterative so that long branches cannot overflow the stack.
  std::vector<Node*> stale{child};
  while (!stale.empty()) {
    Node* n = stale.back();
    stale.pop_back();
    n->cost = objective_->combineCosts(n->parent->cost, n->incoming_cost);
    stale.insert(stale.end(), n->children.begin(), n->children.end());
  }
}

BiRRTstar::Node* BiRRTstar::extend(Tree& tree, const ob::State* sample) {
  Node query;
  query.state = const_cast<ob::State*>(sample);  // only read by the distance function
  Node* nearest = tree.nn->nearest(&query);
  const double d = si_->distance(nearest->state, sample);
  if (d <= 0.0) return nullptr;
  if (d <= range_) return insert(tree, sample, nearest);
  ob::ScopedState<> steered(si_);
  si_->getStateSpace()->interpolate(nearest->state, sample, range_ / d, steered.get());
  return insert(tree, steered.get(), nearest);
}

bool BiRRTstar::connect(Tree& tree, Node* from, const Tree& other, const ob::PlannerTerminationCondition& ptc) {
  Node* target = other.nn->nearest(from);
  ob::ScopedState<> step(si_);
  Node* current = from;
  while (!ptc) {
    const double d = si_->distance(current->state, target->state);
    if (d <= range_) {
      // The joining edge is executed from the start-tree side to the goal-tree side, whichever tree is growing.
      Node* start_side = tree.forward ? current : target;
      Node* goal_side = tree.forward ? target : current;
      if (!si_->checkMotion(start_side->state, goal_side->state)) return false;
      addSolution(start_side, goal_side);
      return true;
    }
    si_->getStateSpace()->interpolate(current->state, target->state, range_ / d, step.get());
    current = insert(tree, step.get(), current);
    if (current == nullptr) return false;
  }
  return false;
}

void BiRRTstar::addSolution(const Node* start_side, const Node* goal_side) {
  connection_start_ = start_side;
  connection_goal_ = goal_side;
  std::vector<const Node*> start_branch;
  for (const Node* n = start_side; n; n = n->parent) start_branch.push_back(n);
  auto path = std::make_shared<ompl::geometric::PathGeometric>(si_);
  for (auto it = start_branch.rbegin(); it != start_branch.rend(); ++it) path->append((*it)->state);
  for (const Node* n = goal_side; n; n = n->parent) path->append(n->state);
  const ob::Cost cost = objective_->combineCosts(
      objective_->combineCosts(start_side->cost, objective_->motionCost(start_side->state, goal_side->state)),
      goal_side->cost);
  OMPL_INFORM("%s: connected the trees (%zu + %zu states), path of %zu states, cost %f", getName().c_str(),
              start_tree_.nodes.size(), goal_tree_.nodes.size(), path->getStateCount(), cost.value());
  pdef_->addSolutionPath(path, false, 0.0, getName());
}

ob::PlannerStatus BiRRTstar::solve(const ob::PlannerTerminationCondition& ptc) {
  checkValidity();
  auto* goal = dynamic_cast<ob::GoalSampleableRegion*>(pdef_->getGoal().get());
  if (goal == nullptr) {
    OMPL_ERROR("%s: the goal is not a GoalSampleableRegion", getName().c_str());
    return ob::PlannerStatus::UNRECOGNIZED_GOAL_TYPE;
  }
  while (const ob::State* start = pis_.nextStart()) addRoot(start_tree_, start);
  if (start_tree_.nodes.empty()) {
    OMPL_ERROR("%s: no valid start state", getName().c_str());
    return ob::PlannerStatus::INVALID_START;
  }
  if (!goal->couldSample()) {
    OMPL_ERROR("%s: the goal region cannot produce samples", getName().c_str());
    return ob::PlannerStatus::INVALID_GOAL;
  }
  if (!sampler_) sampler_ = si_->allocStateSampler();
  OMPL_INFORM("%s: starting with %zu states in the trees", getName().c_str(),
              start_tree_.nodes.size() + goal_tree_.nodes.size());

  ob::ScopedState<> sample(si_);
  bool grow_start = true;
  while (!ptc) {
    // Keep sampling goal roots, one per two goal-tree extensions as RRT-Connect does per two goal-tree nodes.
    // Counting extensions rather than nodes matters with time in the state: a root sampled at a time the start
    // cannot reach (e.g. too early for the speed limit) traps its tree, which would then never earn another root.
    if (goal_tree_.nodes.empty() || pis_.getSampledGoalsCount() < goal_extensions_ / 2) {
      const ob::State* goal_state = goal_tree_.nodes.empty() ? pis_.nextGoal(ptc) : pis_.nextGoal();
      if (goal_state != nullptr) addRoot(goal_tree_, goal_state);
      if (goal_tree_.nodes.empty()) {
        OMPL_ERROR("%s: no valid goal state could be sampled", getName().c_str());
        return ob::PlannerStatus::INVALID_GOAL;
      }
    }
    sampler_->sampleUniform(sample.get());
    Tree& tree = grow_start ? start_tree_ : goal_tree_;
    const Tree& other = grow_start ? goal_tree_ : start_tree_;
    grow_start = !grow_start;
    if (!tree.forward) ++goal_extensions_;
    Node* added = extend(tree, sample.get());
    if (added != nullptr && connect(tree, added, other, ptc)) return ob::PlannerStatus::EXACT_SOLUTION;
  }
  OMPL_INFORM("%s: no connection; %zu start-tree and %zu goal-tree states", getName().c_str(),
              start_tree_.nodes.size(), goal_tree_.nodes.size());
  return ob::PlannerStatus::TIMEOUT;
}

void BiRRTstar::getPlannerData(ob::PlannerData& data) const {
  ob::Planner::getPlannerData(data);
  constexpr int kStartTag = 1;
  constexpr int kGoalTag = 2;
  for (const auto& node : start_tree_.nodes) {
    if (node->parent == nullptr) data.addStartVertex(ob::PlannerDataVertex(node->state, kStartTag));
  }
  for (const auto& node : goal_tree_.nodes) {
    if (node->parent == nullptr) data.addGoalVertex(ob::PlannerDataVertex(node->state, kGoalTag));
  }
  for (const auto& node : start_tree_.nodes) {
    if (node->parent == nullptr) continue;
    data.addEdge(ob::PlannerDataVertex(node->parent->state, kStartTag), ob::PlannerDataVertex(node->state, kStartTag),
                 ob::PlannerDataEdge(), node->incoming_cost);
  }
  for (const auto& node : goal_tree_.nodes) {
    if (node->parent == nullptr) continue;
    data.addEdge(ob::PlannerDataVertex(node->state, kGoalTag), ob::PlannerDataVertex(node->parent->state, kGoalTag),
                 ob::PlannerDataEdge(), node->incoming_cost);
  }
  if (connection_start_ != nullptr) {
    data.addEdge(ob::PlannerDataVertex(connection_start_->state, kStartTag),
                 ob::PlannerDataVertex(connection_goal_->state, kGoalTag), ob::PlannerDataEdge(),
                 objective_->motionCost(connection_start_->state, connection_goal_->state));
  }
}

}  // namespace multi_arm_planner::core
