"""dyngrasp.planning"""

#: The planner's budget a trial gives each plan: configurations checked at most
#: (:class:`~dyngrasp.planning.planner.SeededPlanner`'s ``max_checks``; the controller's
#: ``plan_checks`` default, and what ``dyngrasp bench planning`` plans with).
PLAN_CHECKS = 3000
#: States per plan of CHOMP through MoveIt in the original (its 3 s trajectory every 0.03
#: s), as :mod:`dyngrasp.planning.waypoint_execution` plays them.
CHOMP_STATES = 101
