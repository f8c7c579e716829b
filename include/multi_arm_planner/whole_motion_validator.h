#pragma once
/// \file An OMPL motion validator for checks that certify a whole motion at once (conservative advancement):
/// there is no "last valid state" to report, so a failed motion reports only its start as valid.

#include <ompl/base/MotionValidator.h>
#include <ompl/base/SpaceInformation.h>

#include <utility>

namespace multi_arm_planner::core {

/// \brief Subclasses implement the two-state checkMotion; the last-valid-state variant follows from it.
class WholeMotionValidator : public ompl::base::MotionValidator {
 public:
  using ompl::base::MotionValidator::MotionValidator;
  using ompl::base::MotionValidator::checkMotion;
  bool checkMotion(const ompl::base::State* a, const ompl::base::State* b,
                   std::pair<ompl::base::State*, double>& last_valid) const override {
    const bool ok = checkMotion(a, b);
    if (!ok) {
      if (last_valid.first) si_->copyState(last_valid.first, a);
      last_valid.second = 0.0;
    }
    return ok;
  }
};

}  // namespace multi_arm_planner::core
