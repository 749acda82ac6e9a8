# What the person's actions of the screwing task (services/planner/tasks/screwing.yaml)
# physically do. Format: docs/human.md. Objects and seats are the sim scene's
# (services/sim/workcell.yaml; seats from backend/describe).
task: screwing
actions:                          # wherever no hyperarc entry below says otherwise
  PickUp: [{take: screw}]
  PutDown: [{place: screw, seat: plate_hole}]
  Screwing: [{drive: plate_hole, tool: screwdriver, tip: [0, 0, 0.109], strokes: 40}]
  ScrewingInitial: [{drive: plate_hole, strokes: 3}]
hyperarcs:
  h5:                             # the screw into the plate's hole (plate held by the robot)
    PickUp: [{take: screw}]
    PutDown: [{place: screw, seat: plate_hole}]
  h3:                             # the screwdriver drives the seated screw fully in (the
    # person stops once world/objects shows it driven: some 30 strokes, as each stroke's
    # 60-80 degrees of pronation turn the screw by their projection on the hole's axis)
    PickUp: [{take: screwdriver}]
    Screwing: [{drive: plate_hole, tool: screwdriver, tip: [0, 0, 0.109], strokes: 40}]
  h4:                             # screwing without the screw placed first: the driver only,
    PickUp: [{take: screwdriver}]  # nothing in the hole to drive in (the gesture's 5 strokes)
    Screwing: [{drive: plate_hole, tool: screwdriver, tip: [0, 0, 0.109], strokes: 5}]
  h2:                             # the screwdriver goes back where it was
    PutDown: [{return: screwdriver}]
  h7:                             # plate still on the table: the screw turned in by hand
    PickUp: [{take: screw}]
    ScrewingInitial: [{drive: plate_hole, strokes: 3, keep: true}]
    PutDown: [{release: screw}]
