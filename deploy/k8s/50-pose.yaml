# Pose: N replicas, each the shard <ordinal>/N of the subjects (IMOCAP_POSE_SHARD "ordinal/N"); about 10
# subjects per core at hop 5 (services/pose/README.md). Scaled by replicas, like fusion. A StatefulSet rather than
# a Deployment only for the ordinal: a Deployment's pods have random names, so none would know its share; pose
# keeps no state (no volume), and with podManagementPolicy Parallel it scales like a Deployment.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: imocap-pose
  namespace: imocap
  labels: {app.kubernetes.io/name: pose, app.kubernetes.io/part-of: imocap}
spec:
  serviceName: imocap-pose
  replicas: 2
  podManagementPolicy: Parallel
  selector:
    matchLabels: {app.kubernetes.io/name: pose, app.kubernetes.io/part-of: imocap}
  template:
    metadata:
      labels: {app.kubernetes.io/name: pose, app.kubernetes.io/part-of: imocap}
    spec:
      terminationGracePeriodSeconds: 15
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 20, fsGroup: 20}
      containers:
        - name: pose
          image: imocap:latest
          imagePullPolicy: IfNotPresent
          args: ["pose", "serve"]
          env:
            - {name: IMOCAP_CONFIG, value: /etc/imocap/config/imocap.json5}
            - {name: IMOCAP_POSE_SHARD, value: ordinal/2}
            - name: IMOCAP_INSTANCE
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
          startupProbe:
            exec: {command: ["sh", "-c", "imocap health pose --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 10
            timeoutSeconds: 8
            failureThreshold: 12
          readinessProbe:
            exec: {command: ["sh", "-c", "imocap health pose --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 15
            timeoutSeconds: 8
          livenessProbe:
            exec: {command: ["sh", "-c", "imocap health pose --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 30
            timeoutSeconds: 8
            failureThreshold: 4
          resources:
            requests: {cpu: "1", memory: 512Mi}
            limits: {memory: 2Gi}
          securityContext: {allowPrivilegeEscalation: false, readOnlyRootFilesystem: true, capabilities: {drop: [ALL]}}
          volumeMounts:
            - {name: config, mountPath: /etc/imocap/config, readOnly: true}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: config
          configMap: {name: imocap-config}
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: imocap-pose
  namespace: imocap
  labels: {app.kubernetes.io/name: pose, app.kubernetes.io/part-of: imocap}
spec:
  clusterIP: None
  selector: {app.kubernetes.io/name: pose, app.kubernetes.io/part-of: imocap}
