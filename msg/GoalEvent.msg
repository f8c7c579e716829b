# One thing that happened to a goal, published by the commander on dual_commander/events as it happens (in order;
# not latched). Every goal gets `received` first and exactly one final event: reached, rejected, discarded,
# cleared or expired. Everything the commander's log says about goals and arms is here, typed.
string RECEIVED=received    # the goal arrived; `goal` is the message as received
string QUEUED=queued        # it waits in the queue (again after a refused or failed attempt: `attempt` so far)
string REJECTED=rejected    # final: malformed, the queue is full, or no arm can reach the pose (reason_code says)
string PLANNED=planned      # an arm's Plan found a trajectory (planning_time, estimate, reworks); not committed yet
string REFUSED=refused      # a planning attempt failed (reason_code: the Planner's error code, overrun, ...)
string COMMITTED=committed  # the trajectory is committed (the other arms plan against it; it is sent to the arm's
                            # controller before its start, after the arm's motions committed before it);
                            # reason_code overrun: planning overran its estimate, it starts later, checked again
string STARTED=started      # the trajectory's start time has come: the arm moves
string REACHED=reached      # final: the arm executed its trajectory to the pose
string FAILED=failed        # the execution failed (stopped, controller error, controller lost); retried
string DISCARDED=discarded  # final: its retries ran out at priority 0
string EXPIRED=expired      # final: it waited longer than ~goal_timeout
string CLEARED=cleared      # final: removed from the queue by clear_queue
string MAKE_WAY=make_way    # `arm` goes home so that the goal can be served (goal_id: that goal; the move itself
                            # then shows as committed/started/reached events with goal_id 0)
string STOPPED=stopped      # `arm` was stopped: another arm fell behind its plan, or its motion failed (or
                            # could not be sent in time: its controller's result came late), and could reach it
                            # (reason)
string LATE=late            # `arm` fell behind its plan (reason: by how much); its trajectory is re-timed to its
                            # real progress and no plan is committed against it until it has ended
                            # (reason_code late; ahead when it ran ahead of it), or to its controller's new
                            # speed scaling at once (reason_code speed_scaling); or its motion's start moved
                            # later, checked again, because the motion before ended late (reason_code
                            # start_postponed)
Header header               # stamp: when it happened, on the cell's clock
uint32 goal_id              # the commander's id (1, 2, ... in order of reception); 0: an arm's make-way move home
string event
GoalPose goal               # the goal as received (every event carries it, so a late subscriber knows the goal)
uint8 priority              # the goal's priority now (retries lower it)
string arm                  # the arm concerned; '' while no arm has taken the goal
uint32 attempt              # planning attempts so far (1 for the first)
string reason_code          # machine-readable cause of refused/failed/rejected/discarded/... ('' otherwise)
string reason               # the same in words, as the log says it
float64 planning_time       # s Plan took (planned, committed, refused after planning)
float64 estimate            # s Plan was given (EstimateReworkTime)
uint32 reworks              # stretches reworked in this plan
time start_time             # committed, started, late: when the trajectory starts (absolute; late: as re-timed)
time end_time               # committed, started, late: when it ends
trajectory_msgs/JointTrajectory trajectory  # committed: what the arm executes (header.stamp = start_time)
float64[] reworked_start    # committed: the reworked stretches, s after start_time
float64[] reworked_end
