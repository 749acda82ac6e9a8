# What the person's actions of the four-leg table task (services/planner/tasks/table4.yaml)
# physically do. Format: docs/human.md. Objects and seats are the table scene's
# (services/sim/table.yaml; seats from backend/describe): a leg's slot is a seat on the
# tabletop, fastened by turning the leg by hand.
task: table4
actions:                          # wherever no hyperarc entry below says otherwise
  PickUpLeg1: [{take: leg1}]
  PickUpLeg2: [{take: leg2}]
  PickUpLeg3: [{take: leg3}]
  PickUpLeg4: [{take: leg4}]
  ScrewLeg1: [{place: leg1, seat: leg1_slot}, {drive: leg1_slot, handle: [0, 0, 0.125], strokes: 24}]
  ScrewLeg2: [{place: leg2, seat: leg2_slot}, {drive: leg2_slot, handle: [0, 0, 0.125], strokes: 24}]
  ScrewLeg3: [{place: leg3, seat: leg3_slot}, {drive: leg3_slot, handle: [0, 0, 0.125], strokes: 24}]
  ScrewLeg4: [{place: leg4, seat: leg4_slot}, {drive: leg4_slot, handle: [0, 0, 0.125], strokes: 24}]
hyperarcs:
  h4_human:                       # the robot hands the leg over at the middle pose: the
    # person takes it during the robot's handover (GiveLeg1), then screws it in
    GiveLeg1: [{receive: leg1}]       # during the robot's handover
    ScrewLeg1: [{place: leg1, seat: leg1_slot}, {drive: leg1_slot, handle: [0, 0, 0.125], strokes: 24}]
  h5_human:                       # the person alone: the leg from the table into its slot
    PickUpLeg1: [{take: leg1}]
    ScrewLeg1: [{place: leg1, seat: leg1_slot}, {drive: leg1_slot, handle: [0, 0, 0.125], strokes: 24}]
  h25_human:                      # the robot waits at the middle pose (h21); the person
    # picks the leg up and presents it; the robot takes it from the hand (TakeLeg1)
    PickUpLeg1: [{take: leg1}]
    TakeLeg1: [{give: leg1}]          # during the robot's handover
  h9_human:
    GiveLeg2: [{receive: leg2}]       # during the robot's handover
    ScrewLeg2: [{place: leg2, seat: leg2_slot}, {drive: leg2_slot, handle: [0, 0, 0.125], strokes: 24}]
  h10_human:
    PickUpLeg2: [{take: leg2}]
    ScrewLeg2: [{place: leg2, seat: leg2_slot}, {drive: leg2_slot, handle: [0, 0, 0.125], strokes: 24}]
  h26_human:
    PickUpLeg2: [{take: leg2}]
    TakeLeg2: [{give: leg2}]          # during the robot's handover
  h14_human:
    GiveLeg3: [{receive: leg3}]       # during the robot's handover
    ScrewLeg3: [{place: leg3, seat: leg3_slot}, {drive: leg3_slot, handle: [0, 0, 0.125], strokes: 24}]
  h15_human:
    PickUpLeg3: [{take: leg3}]
    ScrewLeg3: [{place: leg3, seat: leg3_slot}, {drive: leg3_slot, handle: [0, 0, 0.125], strokes: 24}]
  h27_human:
    PickUpLeg3: [{take: leg3}]
    TakeLeg3: [{give: leg3}]          # during the robot's handover
  h19_human:
    GiveLeg4: [{receive: leg4}]       # during the robot's handover
    ScrewLeg4: [{place: leg4, seat: leg4_slot}, {drive: leg4_slot, handle: [0, 0, 0.125], strokes: 24}]
  h20_human:
    PickUpLeg4: [{take: leg4}]
    ScrewLeg4: [{place: leg4, seat: leg4_slot}, {drive: leg4_slot, handle: [0, 0, 0.125], strokes: 24}]
  h28_human:
    PickUpLeg4: [{take: leg4}]
    TakeLeg4: [{give: leg4}]          # during the robot's handover
