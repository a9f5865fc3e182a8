# Fusion: N replicas, each the shard <ordinal>/N of the sensors (IMOCAP_FUSION_SHARD "ordinal/N": pod
# imocap-fusion-1 is shard 1/N). Keep N equal to spec.replicas; to change it, scale to 0 first, then set both
# (deploy/README.md, "Scaling"): every replica saves its sensors' states at SIGTERM into the shared volume, and the
# replica a sensor moves to resumes it from there.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: imocap-fusion
  namespace: imocap
  labels: {app.kubernetes.io/name: fusion, app.kubernetes.io/part-of: imocap}
spec:
  serviceName: imocap-fusion
  replicas: 2
  podManagementPolicy: Parallel      # replicas are peers: start and stop them together
  selector:
    matchLabels: {app.kubernetes.io/name: fusion, app.kubernetes.io/part-of: imocap}
  template:
    metadata:
      labels: {app.kubernetes.io/name: fusion, app.kubernetes.io/part-of: imocap}
    spec:
      terminationGracePeriodSeconds: 20   # SIGTERM: fuse what arrived, save every state, exit
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 20, fsGroup: 20}
      containers:
        - name: fusion
          image: imocap:latest
          imagePullPolicy: IfNotPresent
          args: ["fusion", "serve"]
          env:
            - {name: IMOCAP_CONFIG, value: /etc/imocap/config/imocap.json5}
            - {name: IMOCAP_FUSION_SHARD, value: ordinal/2}
            - name: IMOCAP_INSTANCE
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
          startupProbe:       # a fresh pod compiles the filter first (~90 s of CPU, docs/benchmarks.md)
            exec: {command: ["sh", "-c", "imocap health fusion --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 10
            timeoutSeconds: 8
            failureThreshold: 30
          readinessProbe:
            exec: {command: ["sh", "-c", "imocap health fusion --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 15
            timeoutSeconds: 8
          livenessProbe:      # the token lives in the session: gone when the process or its link to the router is
            exec: {command: ["sh", "-c", "imocap health fusion --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 30
            timeoutSeconds: 8
            failureThreshold: 4
          resources:
            requests: {cpu: 500m, memory: 256Mi}
            limits: {memory: 1Gi}
          securityContext: {allowPrivilegeEscalation: false, readOnlyRootFilesystem: true, capabilities: {drop: [ALL]}}
          volumeMounts:
            - {name: config, mountPath: /etc/imocap/config, readOnly: true}
            - {name: state, mountPath: /var/lib/imocap/fusion}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: config
          configMap: {name: imocap-config}
        - name: state
          persistentVolumeClaim: {claimName: imocap-fusion-state}
        - name: tmp
          emptyDir: {}
---
# Checkpoints of every sensor, shared by all replicas (a sensor that moves to another replica resumes there):
# ReadWriteMany, so the storage class must offer it (NFS, CephFS, EFS, Azure Files, ...).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: imocap-fusion-state
  namespace: imocap
  labels: {app.kubernetes.io/name: fusion, app.kubernetes.io/part-of: imocap}
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests: {storage: 1Gi}
---
# The StatefulSet's governing Service (headless; nothing connects to fusion, it only gives the pods stable names).
apiVersion: v1
kind: Service
metadata:
  name: imocap-fusion
  namespace: imocap
  labels: {app.kubernetes.io/name: fusion, app.kubernetes.io/part-of: imocap}
spec:
  clusterIP: None
  selector: {app.kubernetes.io/name: fusion, app.kubernetes.io/part-of: imocap}
