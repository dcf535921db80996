# Joint (robot, human) pairs of the stool, one per time step (the form of Table 5.2).
name: stool pairs
kind: joint
robot_actions: [bring leg, bring seat, bring rail, bring screws, hold, no action]
human_actions: [bring screws, attach, no action]
no_action_robot: no action
no_action_human: no action
pairs:
  leg 1: [[bring leg, attach]]
  leg 2: [[bring leg, attach]]
  leg 3: [[bring leg, no action], [hold, attach]]
  attach seat: [[bring seat, no action], [hold, attach]]
  gather parts footrest: [[bring rail, bring screws]]
  attach footrest: [[hold, attach]]
