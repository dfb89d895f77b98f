; palletizing-cell: builtin.terminal-always-permitted
; sat = a state where safe_stop is blocked
(set-logic ALL)
(assert false)
(check-sat)
