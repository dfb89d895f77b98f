; construction-crowd: builtin.terminal-always-permitted
; sat = a state where stop is blocked
(set-logic ALL)
(assert false)
(check-sat)
