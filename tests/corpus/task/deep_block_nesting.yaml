# expect: nested more than 32
name: mini
description: a small valid task
motions: [fetching, screwing]
objects: [part, lid, tool]
actions:
  fetch_part: {motion: fetching, object: part, duration: 2.0}
  screw_part: {motion: screwing, object: part, duration: 5.0}
  fetch_lid: {motion: fetching, object: lid, duration: 2.0}
robot_actions:
  deliver_tool: {motion: delivering, object: tool}
subtasks:
  mount_part:
    steps: [fetch_part, {action: screw_part, needs: deliver_tool}]
  place_lid:
    steps: [fetch_lid]
precedence:
  - [mount_part, place_lid]
extra:
  k0:
    k1:
      k2:
        k3:
          k4:
            k5:
              k6:
                k7:
                  k8:
                    k9:
                      k10:
                        k11:
                          k12:
                            k13:
                              k14:
                                k15:
                                  k16:
                                    k17:
                                      k18:
                                        k19:
                                          k20:
                                            k21:
                                              k22:
                                                k23:
                                                  k24:
                                                    k25:
                                                      k26:
                                                        k27:
                                                          k28:
                                                            k29:
                                                              k30:
                                                                k31:
                                                                  k32:
                                                                    k33:
                                                                      k34:
                                                                        k35:
                                                                          k36:
                                                                            k37:
                                                                              k38:
                                                                                k39:
                                                                                  leaf
