# The grid link of each cell, reachable inside the cluster by name (the grid file's `link`).
apiVersion: v1
kind: Service
metadata:
  name: swell-cell-0-0-link
  namespace: swell
spec:
  selector:
    app: swell
    swell.cell: "0-0"
  ports:
    - name: link
      port: 5433
      targetPort: 5433
      protocol: UDP
---
apiVersion: v1
kind: Service
metadata:
  name: swell-cell-1-0-link
  namespace: swell
spec:
  selector:
    app: swell
    swell.cell: "1-0"
  ports:
    - name: link
      port: 5433
      targetPort: 5433
      protocol: UDP
---
apiVersion: v1
kind: Service
metadata:
  name: swell-cell-0-1-link
  namespace: swell
spec:
  selector:
    app: swell
    swell.cell: "0-1"
  ports:
    - name: link
      port: 5433
      targetPort: 5433
      protocol: UDP
---
apiVersion: v1
kind: Service
metadata:
  name: swell-cell-1-1-link
  namespace: swell
spec:
  selector:
    app: swell
    swell.cell: "1-1"
  ports:
    - name: link
      port: 5433
      targetPort: 5433
      protocol: UDP
