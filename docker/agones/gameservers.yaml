# One Agones GameServer per cell: cells are not interchangeable (each owns a part of the
# sea and the ships in it), so they are GameServers with fixed cells rather than a Fleet
# of identical replicas. The game port is Static (the grid file names it); the grid link
# is cluster-internal, through a Service per cell (services.yaml). The server calls the SDK
# sidecar's Ready / Health / Shutdown over HTTP (image built with --features agones), and
# its plain /healthz backs the container probes. State: each cell's redb store lives on a
# PersistentVolumeClaim, so a rescheduled cell restores its ships.
apiVersion: v1
kind: Namespace
metadata:
  name: swell
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: swell-cell-0-0-data
  namespace: swell
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: agones.dev/v1
kind: GameServer
metadata:
  name: swell-cell-0-0
  namespace: swell
  labels:
    app: swell
    swell.cell: "0-0"
spec:
  ports:
    - name: game
      portPolicy: Static
      hostPort: 7701
      containerPort: 4433
      protocol: UDP
  health:
    initialDelaySeconds: 10
    periodSeconds: 5
    failureThreshold: 3
  sdkServer:
    logLevel: Info
  template:
    metadata:
      labels:
        app: swell
        swell.cell: "0-0"
    spec:
      terminationGracePeriodSeconds: 20
      containers:
        - name: swell-server
          image: swell-server:latest
          args: ["--scene", "/opt/swell/scenes/open_ocean.toml", "--grid", "/etc/swell/grid.toml",
                 "--cell", "0,0", "--grid-secret-file", "/etc/swell-secret/secret", "--cert-out", "/data/cert.der"]
          env:
            - name: SWELL_GRACE_S
              value: "10"
          ports:
            - name: link
              containerPort: 5433
              protocol: UDP
            - name: health
              containerPort: 8080
              protocol: TCP
          readinessProbe:
            httpGet: {path: /healthz, port: 8080}
            periodSeconds: 2
          livenessProbe:
            httpGet: {path: /healthz, port: 8080}
            initialDelaySeconds: 10
            periodSeconds: 5
          volumeMounts:
            - {name: grid, mountPath: /etc/swell, readOnly: true}
            - {name: secret, mountPath: /etc/swell-secret, readOnly: true}
            - {name: data, mountPath: /data}
      volumes:
        - name: grid
          configMap: {name: swell-grid}
        - name: secret
          secret: {secretName: swell-grid-secret}
        - name: data
          persistentVolumeClaim: {claimName: swell-cell-0-0-data}
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: swell-cell-1-0-data
  namespace: swell
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: agones.dev/v1
kind: GameServer
metadata:
  name: swell-cell-1-0
  namespace: swell
  labels:
    app: swell
    swell.cell: "1-0"
spec:
  ports:
    - name: game
      portPolicy: Static
      hostPort: 7702
      containerPort: 4433
      protocol: UDP
  health:
    initialDelaySeconds: 10
    periodSeconds: 5
    failureThreshold: 3
  sdkServer:
    logLevel: Info
  template:
    metadata:
      labels:
        app: swell
        swell.cell: "1-0"
    spec:
      terminationGracePeriodSeconds: 20
      containers:
        - name: swell-server
          image: swell-server:latest
          args: ["--scene", "/opt/swell/scenes/open_ocean.toml", "--grid", "/etc/swell/grid.toml",
                 "--cell", "1,0", "--grid-secret-file", "/etc/swell-secret/secret", "--cert-out", "/data/cert.der"]
          env:
            - name: SWELL_GRACE_S
              value: "10"
          ports:
            - name: link
              containerPort: 5433
              protocol: UDP
            - name: health
              containerPort: 8080
              protocol: TCP
          readinessProbe:
            httpGet: {path: /healthz, port: 8080}
            periodSeconds: 2
          livenessProbe:
            httpGet: {path: /healthz, port: 8080}
            initialDelaySeconds: 10
            periodSeconds: 5
          volumeMounts:
            - {name: grid, mountPath: /etc/swell, readOnly: true}
            - {name: secret, mountPath: /etc/swell-secret, readOnly: true}
            - {name: data, mountPath: /data}
      volumes:
        - name: grid
          configMap: {name: swell-grid}
        - name: secret
          secret: {secretName: swell-grid-secret}
        - name: data
          persistentVolumeClaim: {claimName: swell-cell-1-0-data}
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: swell-cell-0-1-data
  namespace: swell
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: agones.dev/v1
kind: GameServer
metadata:
  name: swell-cell-0-1
  namespace: swell
  labels:
    app: swell
    swell.cell: "0-1"
spec:
  ports:
    - name: game
      portPolicy: Static
      hostPort: 7703
      containerPort: 4433
      protocol: UDP
  health:
    initialDelaySeconds: 10
    periodSeconds: 5
    failureThreshold: 3
  sdkServer:
    logLevel: Info
  template:
    metadata:
      labels:
        app: swell
        swell.cell: "0-1"
    spec:
      terminationGracePeriodSeconds: 20
      containers:
        - name: swell-server
          image: swell-server:latest
          args: ["--scene", "/opt/swell/scenes/open_ocean.toml", "--grid", "/etc/swell/grid.toml",
                 "--cell", "0,1", "--grid-secret-file", "/etc/swell-secret/secret", "--cert-out", "/data/cert.der"]
          env:
            - name: SWELL_GRACE_S
              value: "10"
          ports:
            - name: link
              containerPort: 5433
              protocol: UDP
            - name: health
              containerPort: 8080
              protocol: TCP
          readinessProbe:
            httpGet: {path: /healthz, port: 8080}
            periodSeconds: 2
          livenessProbe:
            httpGet: {path: /healthz, port: 8080}
            initialDelaySeconds: 10
            periodSeconds: 5
          volumeMounts:
            - {name: grid, mountPath: /etc/swell, readOnly: true}
            - {name: secret, mountPath: /etc/swell-secret, readOnly: true}
            - {name: data, mountPath: /data}
      volumes:
        - name: grid
          configMap: {name: swell-grid}
        - name: secret
          secret: {secretName: swell-grid-secret}
        - name: data
          persistentVolumeClaim: {claimName: swell-cell-0-1-data}
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: swell-cell-1-1-data
  namespace: swell
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: agones.dev/v1
kind: GameServer
metadata:
  name: swell-cell-1-1
  namespace: swell
  labels:
    app: swell
    swell.cell: "1-1"
spec:
  ports:
    - name: game
      portPolicy: Static
      hostPort: 7704
      containerPort: 4433
      protocol: UDP
  health:
    initialDelaySeconds: 10
    periodSeconds: 5
    failureThreshold: 3
  sdkServer:
    logLevel: Info
  template:
    metadata:
      labels:
        app: swell
        swell.cell: "1-1"
    spec:
      terminationGracePeriodSeconds: 20
      containers:
        - name: swell-server
          image: swell-server:latest
          args: ["--scene", "/opt/swell/scenes/open_ocean.toml", "--grid", "/etc/swell/grid.toml",
                 "--cell", "1,1", "--grid-secret-file", "/etc/swell-secret/secret", "--cert-out", "/data/cert.der"]
          env:
            - name: SWELL_GRACE_S
              value: "10"
          ports:
            - name: link
              containerPort: 5433
              protocol: UDP
            - name: health
              containerPort: 8080
              protocol: TCP
          readinessProbe:
            httpGet: {path: /healthz, port: 8080}
            periodSeconds: 2
          livenessProbe:
            httpGet: {path: /healthz, port: 8080}
            initialDelaySeconds: 10
            periodSeconds: 5
          volumeMounts:
            - {name: grid, mountPath: /etc/swell, readOnly: true}
            - {name: secret, mountPath: /etc/swell-secret, readOnly: true}
            - {name: data, mountPath: /data}
      volumes:
        - name: grid
          configMap: {name: swell-grid}
        - name: secret
          secret: {secretName: swell-grid-secret}
        - name: data
          persistentVolumeClaim: {claimName: swell-cell-1-1-data}
