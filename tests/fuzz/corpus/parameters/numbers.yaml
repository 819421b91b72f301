a: 1e400
b: -.inf
c: .nan
d: 0x7fffffffffffffff
e: 99999999999999999999
