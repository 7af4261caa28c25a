# The grid file every cell reads. Replace swell.example.invalid with the address players
# reach the game nodes at (one node pool, static host ports, one per cell).
apiVersion: v1
kind: ConfigMap
metadata:
  name: swell-grid
  namespace: swell
data:
  grid.toml: |
    [grid]
    cols = 2
    rows = 2
    cell_size_m = 2000.0
    origin_m = [-2000.0, -2000.0]
    hysteresis_m = 20.0
    epoch_unix_s = 1767225600.0
    
    [[cell]]
    x = 0
    y = 0
    addr = "swell.example.invalid:7701"   # public address of the node and the static host port
    link = "swell-cell-0-0-link.swell.svc.cluster.local:5433"
    
    [[cell]]
    x = 1
    y = 0
    addr = "swell.example.invalid:7702"   # public address of the node and the static host port
    link = "swell-cell-1-0-link.swell.svc.cluster.local:5433"
    
    [[cell]]
    x = 0
    y = 1
    addr = "swell.example.invalid:7703"   # public address of the node and the static host port
    link = "swell-cell-0-1-link.swell.svc.cluster.local:5433"
    
    [[cell]]
    x = 1
    y = 1
    addr = "swell.example.invalid:7704"   # public address of the node and the static host port
    link = "swell-cell-1-1-link.swell.svc.cluster.local:5433"
