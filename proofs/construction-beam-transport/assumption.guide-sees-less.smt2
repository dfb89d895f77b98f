; construction-beam-transport: assumption guide-sees-less: P.v_guide <= P.v_slow
(set-logic ALL)
(assert (not (<= (/ 1.0 4.0) (/ 3602879701896397.0 9007199254740992.0))))
(check-sat)
