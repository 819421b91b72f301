a: &x [1, 2]
b: *x
c: !!binary aGVsbG8=
? [complex, key]
: 1
