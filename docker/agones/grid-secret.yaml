# The grid secret (at least 16 bytes). Create it from a random value instead of applying
# this file as is:
#   kubectl -n swell create secret generic swell-grid-secret --from-literal=secret=$(openssl rand -hex 32)
apiVersion: v1
kind: Secret
metadata:
  name: swell-grid-secret
  namespace: swell
type: Opaque
stringData:
  secret: replace-me-with-a-random-secret-of-32-bytes
