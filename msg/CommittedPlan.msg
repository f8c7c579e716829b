# A plan the Commander committed for one arm (published on dual_commander/committed, once per commit): what the
# arm is about to execute and how it came about. Observers (rviz markers, the demo's recorder) read it.
Header header                             # stamp: when it was committed
uint32 goal_id                            # 0: no goal of the user's, a make-way move home
string arm
trajectory_msgs/JointTrajectory trajectory  # header.stamp: the absolute start time; points relative to it
float64[] reworked_start                  # reworked stretches, seconds after the trajectory's start
float64[] reworked_end
uint32 reworks
time planning_started                     # when this attempt's planning began
float64 planning_time                     # seconds Plan took
float64 estimate                          # seconds Plan was given (EstimateReworkTime)
uint32 attempt                            # 1 for the goal's first attempt
