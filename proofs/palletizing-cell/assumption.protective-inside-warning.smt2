; palletizing-cell: assumption protective-inside-warning: P.d_stop < P.d_slow
(set-logic ALL)
(assert (not (< (/ 3602879701896397.0 4503599627370496.0) 2.0)))
(check-sat)
