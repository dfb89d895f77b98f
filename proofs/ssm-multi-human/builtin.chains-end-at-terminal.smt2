; ssm-multi-human: builtin.chains-end-at-terminal
; sat = a candidate whose chain never reaches protective_stop
(set-logic ALL)
(declare-datatypes ((|enum:behaviour| 0)) (((|behaviour!0|) (|behaviour!1|) (|behaviour!2|))))
(declare-const |candidate| |enum:behaviour|)
(define-fun |fallback| ((b |enum:behaviour|)) |enum:behaviour| (ite (= b |behaviour!0|) |behaviour!1| (ite (= b |behaviour!1|) |behaviour!2| |behaviour!2|)))
(assert (not (= (|fallback| (|fallback| (|fallback| |candidate|))) |behaviour!2|)))
(check-sat)
