; construction-crowd: assumption slow-below-continue: P.v_slow <= P.v_min
(set-logic ALL)
(assert (not (<= (/ 3602879701896397.0 9007199254740992.0) (/ 5404319552844595.0 9007199254740992.0))))
(check-sat)
