# case1 after a fault (issue 11 worked example): module m01 is dead and carried as payload
# (max_thrust 0 = passive), modules m05 and m12 are removed. Re-plan it from a case1 plan:
#   modquad-plan case1 --seed 1 --output case1.json
#   modquad-plan case1_fault --from case1.json --max-moves 4 --seed 1
name: case1_fault
description: case1 with m01 passive (dead, carried) and m05, m12 removed
modules:
  - {id: m01, mass: 3.476, inertia: [0.13396, 0.13396, 0.043173], max_thrust: 0.0}
  - {id: m02, mass: 3.8164, inertia: [0.148711, 0.148711, 0.045443], max_thrust: 60.0}
  - {id: m03, mass: 2.3543, inertia: [0.085353, 0.085353, 0.035695], max_thrust: 60.0}
  - {id: m04, mass: 4.3999, inertia: [0.173996, 0.173996, 0.049333], max_thrust: 60.0}
  - {id: m06, mass: 2.8774, inertia: [0.108021, 0.108021, 0.039183], max_thrust: 60.0}
  - {id: m07, mass: 4.9713, inertia: [0.198756, 0.198756, 0.053142], max_thrust: 60.0}
  - {id: m08, mass: 2.0412, inertia: [0.071785, 0.071785, 0.033608], max_thrust: 60.0}
  - {id: m09, mass: 3.1152, inertia: [0.118325, 0.118325, 0.040768], max_thrust: 60.0}
  - {id: m10, mass: 2.0773, inertia: [0.07335, 0.07335, 0.033849], max_thrust: 60.0}
  - {id: m11, mass: 4.8797, inertia: [0.194787, 0.194787, 0.052531], max_thrust: 60.0}
  - {id: m13, mass: 2.3235, inertia: [0.084018, 0.084018, 0.03549], max_thrust: 60.0}
  - {id: m14, mass: 5.1283, inertia: [0.20556, 0.20556, 0.054189], max_thrust: 60.0}
  - {id: m15, mass: 2.7213, inertia: [0.101256, 0.101256, 0.038142], max_thrust: 60.0}
  - {id: m16, mass: 4.3873, inertia: [0.17345, 0.17345, 0.049249], max_thrust: 60.0}
  - {id: m17, mass: 5.1294, inertia: [0.205607, 0.205607, 0.054196], max_thrust: 60.0}
  - {id: m18, mass: 4.7779, inertia: [0.190376, 0.190376, 0.051853], max_thrust: 60.0}
  - {id: m19, mass: 3.1, inertia: [0.117667, 0.117667, 0.040667], max_thrust: 60.0}
  - {id: m20, mass: 3.2838, inertia: [0.125631, 0.125631, 0.041892], max_thrust: 60.0}
  - {id: m21, mass: 1.8975, inertia: [0.065558, 0.065558, 0.03265], max_thrust: 60.0}
  - {id: m22, mass: 2.8354, inertia: [0.106201, 0.106201, 0.038903], max_thrust: 60.0}
  - {id: m23, mass: 2.2906, inertia: [0.082593, 0.082593, 0.035271], max_thrust: 60.0}
  - {id: m24, mass: 3.0095, inertia: [0.113745, 0.113745, 0.040063], max_thrust: 60.0}
  - {id: m25, mass: 4.3159, inertia: [0.170356, 0.170356, 0.048773], max_thrust: 60.0}
  - {id: m26, mass: 2.8273, inertia: [0.10585, 0.10585, 0.038849], max_thrust: 60.0}
  - {id: m27, mass: 1.833, inertia: [0.062763, 0.062763, 0.03222], max_thrust: 60.0}
  - {id: m28, mass: 3.7545, inertia: [0.146028, 0.146028, 0.04503], max_thrust: 60.0}
  - {id: m29, mass: 3.202, inertia: [0.122087, 0.122087, 0.041347], max_thrust: 60.0}
  - {id: m30, mass: 2.4466, inertia: [0.089353, 0.089353, 0.036311], max_thrust: 60.0}
