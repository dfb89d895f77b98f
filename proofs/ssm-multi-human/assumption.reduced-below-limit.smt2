; ssm-multi-human: assumption reduced-below-limit: P.v_red <= P.v_max
(set-logic ALL)
(assert (not (<= (/ 1.0 4.0) (/ 3.0 2.0))))
(check-sat)
