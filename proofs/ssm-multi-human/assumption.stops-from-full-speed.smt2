; ssm-multi-human: assumption stops-from-full-speed: P.v_max <= P.a_s * P.T_s
(set-logic ALL)
(assert (not (<= (/ 3.0 2.0) (/ 3.0 2.0))))
(check-sat)
