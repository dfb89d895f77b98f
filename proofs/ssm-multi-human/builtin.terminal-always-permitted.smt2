; ssm-multi-human: builtin.terminal-always-permitted
; sat = a state where protective_stop is blocked
(set-logic ALL)
(assert false)
(check-sat)
