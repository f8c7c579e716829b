#include "multi_arm_planner/srdf.h"

#include <tinyxml2.h>

#include <cmath>
#include <cstdlib>
#include <stdexcept>

namespace multi_arm_planner::core {
namespace {

std::string attribute(const tinyxml2::XMLElement* e, const char* name, const std::string& where) {
  const char* value = e->Attribute(name);
  if (!value || !*value) throw std::invalid_argument("SRDF: " + where + " needs the attribute '" + name + "'");
  return value;
}

}  // namespace

const GroupState* Srdf::findState(const std::string& group, const std::string& name) const {
  for (const auto& s : group_states)
    if (s.group == group && s.name == name) return &s;
  return nullptr;
}

Srdf parseSrdf(const std::string& xml) {
  Srdf srdf;
  if (xml.find_first_not_of(" \t\r\n") == std::string::npos) return srdf;
  tinyxml2::XMLDocument doc;
  if (doc.Parse(xml.c_str(), xml.size()) != tinyxml2::XML_SUCCESS)
    throw std::invalid_argument(std::string("SRDF is not valid XML: ") + doc.ErrorStr());
  const tinyxml2::XMLElement* robot = doc.FirstChildElement("robot");
  if (!robot) throw std::invalid_argument("SRDF has no <robot> element");
  for (auto* e = robot->FirstChildElement("disable_collisions"); e; e = e->NextSiblingElement("disable_collisions"))
    srdf.disabled_collisions.emplace_back(attribute(e, "link1", "disable_collisions"),
                                          attribute(e, "link2", "disable_collisions"));
  for (auto* e = robot->FirstChildElement("group_state"); e; e = e->NextSiblingElement("group_state")) {
    GroupState state{attribute(e, "name", "group_state"), attribute(e, "group", "group_state"), {}};
    const std::string where = "group_state " + state.name;
    for (auto* j = e->FirstChildElement("joint"); j; j = j->NextSiblingElement("joint")) {
      const std::string joint = attribute(j, "name", where + " joint");
      const std::string text = attribute(j, "value", where + " joint " + joint);
      char* end = nullptr;
      const double value = std::strtod(text.c_str(), &end);  // one value: the cell's joints have one each
      if (end == text.c_str() || !std::isfinite(value))
        throw std::invalid_argument("SRDF: " + where + ": joint " + joint + " has the value '" + text + "'");
      state.joints[joint] = value;
    }
    srdf.group_states.push_back(state);
  }
  return srdf;
}

}  // namespace multi_arm_planner::core
