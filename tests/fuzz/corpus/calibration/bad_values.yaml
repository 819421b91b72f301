%YAML:1.0
width: 0
height: -1
fx: .nan
