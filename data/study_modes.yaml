# The user-study tasks (data/scenarios/{put_into_bowl,swap,put_into_occupied_bowl}.yaml: scene and
# success checks) performed three ways, for `gesturebot bench scenarios`:
#   teleop     direct teleoperation: a task plan for the simulated teleoperator
#              (people/teleoperator.py, source "teleop"; grammar in its README)
#   low_level  one simple action sentence per manipulation (pick X; put held into a container;
#              place held at a pointed table point), waiting for the robot between sentences
#   high_level the scenario's own sentence (the executor works out the steps)
# Gesture modes run with use_feedback (the user re-aims when the system selects another object).
# Table points (x,y,z world, m) are where a person would point: free spots between the objects;
# a table point is held longer (1.5 s) with a small residual error (0.5 deg instead of the user's
# bias): the user adjusts the aim until the viewer's marker sits on the spot (a low hand points at
# the table at a grazing angle, so 3 deg of bias would put the spot 10-15 cm off);
# "@start" names where an object stood at the beginning (the teleoperator remembers it).
put_into_bowl:
  teleop: "thumbsup | reach can; close; lift; over bowl; lower; open; lift | thumbsup"
  low_level: "grab; point can | pinch; point bowl"
  high_level: scenario
swap:
  teleop: >-
    thumbsup | reach can; close; lift; over 0.40,0.0; lower; open; lift;
    reach bowl rim; close; lift; over can@start; lower; open; lift;
    reach can; close; lift; over bowl@start; lower; open; lift | thumbsup
  # place the can at a free spot, the bowl where the can stood, the can where the bowl stood
  low_level: >-
    grab; point can | grab; point 0.40,0.0,0 error=0.5 hold=1.5 | grab; point bowl |
    grab; point {can},0 error=0.5 hold=1.5 | grab; point can | grab; point {bowl},0 error=0.5 hold=1.5
  high_level: scenario
put_into_occupied_bowl:
  teleop: >-
    thumbsup | reach cube; close; lift; over 0.40,0.05; lower; open; lift;
    reach can; close; lift; over bowl; lower; open; lift | thumbsup
  low_level: "grab; point cube error=0.5 hold=1.5 | grab; point 0.40,0.05,0 error=0.5 hold=1.5 | grab; point can | pinch; point bowl"
  high_level: scenario
