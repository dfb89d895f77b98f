; construction-beam-transport: assumption guide-clearance-inside-zone: P.guide_min < P.guide_radius
(set-logic ALL)
(assert (not (< (/ 1.0 2.0) 1.0)))
(check-sat)
