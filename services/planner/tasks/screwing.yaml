# The screwing task of Darvish, Bruno, Simetti, Mastrogiovanni, Casalino, "An adaptive
# human-robot cooperation framework for assembly-like tasks" (AIRO 2017, CEUR Vol-1834
# paper 9): Baxter holds a plate with both arms while the human places a screw and drives it.
# Graph, costs and action lists verbatim from the authors' code (see the description);
# agents renamed and a vocabulary added for this project's services. Pose names are this
# project's names for the sim scene's targets: the authors' code gives only point indices.
name: screwing
description: >-
  Darvish et al., AIRO 2017 screwing task. Structure and costs from github.com/kouroshD/ANDOR
  andor/files/screwing_task.txt; per-hyperarc actions from kouroshD/AI_Planner
  seq_planner/files/State_Action_List.txt. h8's first action (Approach-Point-0) is done by the
  left arm as written there, although Action_Definition_List declares it for the right arm.
root: screwedPlate_finalPos
agents:
  human: {kind: human}
  left_arm: {kind: robot, arm: left}
  right_arm: {kind: robot, arm: right}
  both_arms: {kind: robot, arm: both, uses: [left_arm, right_arm]}  # the paper's LeftArm+RightArm
actions:
  # human actions <- gesture labels of the activity recogniser
  PickUp: {gesture: pick_up}
  PutDown: {gesture: put_down}
  Screwing: {gesture: screwing}
  ScrewingInitial: {gesture: screwing}        # first turns of the screw, plate still on the table
  # robot actions -> controller commands (the arm comes from the agent)
  Approach-Point-0: {command: position, pose: plate_approach}
  Approach-Point-1: {command: position, pose: plate_pregrasp}
  Grasp: {command: grasp, object: plate}
  Approach-Point-2: {command: position, pose: plate_lift}
  Approach-Point-3: {command: position, pose: plate_centre}
  Approach-Point-4: {command: position, pose: plate_second_approach}
  Approach-Point-5: {command: position, pose: plate_second_pregrasp}
  Approach-Point-11: {command: position, pose: screw_pose}
  Stop: {command: stop}
  HoldOn: {command: hold, object: plate}
  UnGrasp: {command: leave, object: plate}
  Approach-Point-6: {command: position, pose: retreat}
  Approach-Point-7: {command: position, pose: final_approach}
  Approach-Point-8: {command: position, pose: final_pose}
  Approach-Point-9: {command: position, pose: home}
  Approach-Point-10: {command: position, pose: home}
nodes:
  - {name: screwedPlate_finalPos}
  - {name: driver_finalPos}
  - {name: plate_screw_driver_screwPos, cost: 2}
  - {name: plate_screw_screwPos, cost: 1}
  - {name: plate_screwPos, cost: 1}
  - {name: plate_screw_initialPos, cost: 1}
  - {name: plate_initialPos, solved: true}
  - {name: screw_initialPos, solved: true}
  - {name: driver_initialPos, solved: true}
hyperarcs:
  - name: h1
    parent: screwedPlate_finalPos
    children: [driver_finalPos]
    cost: 5
    actions:
      - {action: UnGrasp, agent: right_arm}
      - {action: Approach-Point-6, agent: right_arm}
      - {action: Approach-Point-7, agent: left_arm}
      - {action: Approach-Point-8, agent: left_arm}
      - {action: UnGrasp, agent: left_arm}
      - {action: Approach-Point-9, agent: right_arm}
      - {action: Approach-Point-10, agent: left_arm}
  - name: h2
    parent: driver_finalPos
    children: [plate_screw_driver_screwPos]
    cost: 10
    actions:
      - {action: PutDown, agent: human}
      - {action: Stop, agent: left_arm}
      - {action: Stop, agent: right_arm}
      - {action: HoldOn, agent: left_arm}
      - {action: HoldOn, agent: right_arm}
  - name: h3
    parent: plate_screw_driver_screwPos
    children: [plate_screw_screwPos, driver_initialPos]
    cost: 4
    actions:
      - {action: PickUp, agent: human}
      - {action: Screwing, agent: human}
  - name: h4
    parent: plate_screw_driver_screwPos
    children: [plate_screwPos, screw_initialPos, driver_initialPos]
    cost: 2
    actions:
      - {action: PickUp, agent: human}
      - {action: Screwing, agent: human}
  - name: h5
    parent: plate_screw_screwPos
    children: [plate_screwPos, screw_initialPos]
    cost: 3
    actions:
      - {action: PickUp, agent: human}
      - {action: PutDown, agent: human}
  - name: h6
    parent: plate_screw_screwPos
    children: [plate_screw_initialPos]
    cost: 3
    actions:
      - {action: Approach-Point-0, agent: right_arm}
      - {action: Approach-Point-1, agent: right_arm}
      - {action: Grasp, agent: right_arm}
      - {action: Approach-Point-2, agent: right_arm}
      - {action: Approach-Point-3, agent: right_arm}
      - {action: Approach-Point-4, agent: left_arm}
      - {action: Approach-Point-5, agent: left_arm}
      - {action: Grasp, agent: left_arm}
      - {action: Approach-Point-11, agent: both_arms}
  - name: h7
    parent: plate_screw_initialPos
    children: [plate_initialPos, screw_initialPos]
    cost: 3
    actions:
      - {action: PickUp, agent: human}
      - {action: ScrewingInitial, agent: human}
      - {action: PutDown, agent: human}
  - name: h8
    parent: plate_screwPos
    children: [plate_initialPos]
    cost: 3
    actions:
      - {action: Approach-Point-0, agent: left_arm}
      - {action: Approach-Point-1, agent: right_arm}
      - {action: Grasp, agent: right_arm}
      - {action: Approach-Point-2, agent: right_arm}
      - {action: Approach-Point-3, agent: right_arm}
      - {action: Approach-Point-4, agent: left_arm}
      - {action: Approach-Point-5, agent: left_arm}
      - {action: Grasp, agent: left_arm}
      - {action: Approach-Point-11, agent: right_arm}
