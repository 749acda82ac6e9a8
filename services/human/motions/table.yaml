# What the person's actions of the two-leg table task (services/planner/tasks/table.yaml)
# physically do. Format: docs/human.md. Objects and seats are the table scene's
# (services/sim/table.yaml; seats from backend/describe): a leg's slot is a seat on the
# tabletop, fastened by turning the leg by hand.
task: table
actions:                          # wherever no hyperarc entry below says otherwise
  PickUpLeg1: [{take: leg1}]
  PickUpLeg2: [{take: leg2}]
  ScrewLeg1: [{place: leg1, seat: leg1_slot}, {drive: leg1_slot, handle: [0, 0, 0.125], strokes: 24}]
  ScrewLeg2: [{place: leg2, seat: leg2_slot}, {drive: leg2_slot, handle: [0, 0, 0.125], strokes: 24}]
hyperarcs:
  h4_human:                       # the robot hands leg 1 over at the middle pose: the person
    # takes it during the robot's handover (GiveLeg1), then screws it in
    GiveLeg1: [{receive: leg1}]       # during the robot's handover
    ScrewLeg1: [{place: leg1, seat: leg1_slot}, {drive: leg1_slot, handle: [0, 0, 0.125], strokes: 24}]
  h5_human:                       # the person alone: leg 1 from the table into its slot
    PickUpLeg1: [{take: leg1}]
    ScrewLeg1: [{place: leg1, seat: leg1_slot}, {drive: leg1_slot, handle: [0, 0, 0.125], strokes: 24}]
  h9_human:
    GiveLeg2: [{receive: leg2}]       # during the robot's handover
    ScrewLeg2: [{place: leg2, seat: leg2_slot}, {drive: leg2_slot, handle: [0, 0, 0.125], strokes: 24}]
  h10_human:
    PickUpLeg2: [{take: leg2}]
    ScrewLeg2: [{place: leg2, seat: leg2_slot}, {drive: leg2_slot, handle: [0, 0, 0.125], strokes: 24}]
