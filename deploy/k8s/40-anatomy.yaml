# Anatomy: N replicas, each the shard <ordinal>/N of the subjects (IMOCAP_ANATOMY_SHARD "ordinal/N"), as fusion.
# Accepted calibrations live in a shared volume, so a subject that moves to another replica (N changed) keeps its
# calibration and is not asked for a new I-pose.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: imocap-anatomy
  namespace: imocap
  labels: {app.kubernetes.io/name: anatomy, app.kubernetes.io/part-of: imocap}
spec:
  serviceName: imocap-anatomy
  replicas: 1
  podManagementPolicy: Parallel
  selector:
    matchLabels: {app.kubernetes.io/name: anatomy, app.kubernetes.io/part-of: imocap}
  template:
    metadata:
      labels: {app.kubernetes.io/name: anatomy, app.kubernetes.io/part-of: imocap}
    spec:
      terminationGracePeriodSeconds: 15
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 20, fsGroup: 20}
      containers:
        - name: anatomy
          image: imocap:latest
          imagePullPolicy: IfNotPresent
          args: ["anatomy", "serve"]
          env:
            - {name: IMOCAP_CONFIG, value: /etc/imocap/config/imocap.json5}
            - {name: IMOCAP_ANATOMY_SHARD, value: ordinal/1}
            - name: IMOCAP_INSTANCE
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
          startupProbe:
            exec: {command: ["sh", "-c", "imocap health anatomy --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 10
            timeoutSeconds: 8
            failureThreshold: 12
          readinessProbe:
            exec: {command: ["sh", "-c", "imocap health anatomy --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 15
            timeoutSeconds: 8
          livenessProbe:
            exec: {command: ["sh", "-c", "imocap health anatomy --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 30
            timeoutSeconds: 8
            failureThreshold: 4
          resources:
            requests: {cpu: 250m, memory: 256Mi}
            limits: {memory: 1Gi}
          securityContext: {allowPrivilegeEscalation: false, readOnlyRootFilesystem: true, capabilities: {drop: [ALL]}}
          volumeMounts:
            - {name: config, mountPath: /etc/imocap/config, readOnly: true}
            - {name: state, mountPath: /var/lib/imocap/anatomy}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: config
          configMap: {name: imocap-config}
        - name: state
          persistentVolumeClaim: {claimName: imocap-anatomy-state}
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: imocap-anatomy-state
  namespace: imocap
  labels: {app.kubernetes.io/name: anatomy, app.kubernetes.io/part-of: imocap}
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests: {storage: 256Mi}
---
apiVersion: v1
kind: Service
metadata:
  name: imocap-anatomy
  namespace: imocap
  labels: {app.kubernetes.io/name: anatomy, app.kubernetes.io/part-of: imocap}
spec:
  clusterIP: None
  selector: {app.kubernetes.io/name: anatomy, app.kubernetes.io/part-of: imocap}
