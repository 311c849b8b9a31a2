# nfdt-server: one GPU per pod. Rolling updates add a pod before removing one
# (maxUnavailable 0) and only route to pods whose gRPC health is SERVING,
# which the server reports after its warm-up frame; a stopping pod first
# leaves the Service (preStop), then drains its streams on SIGTERM.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: nfdt-server
  labels:
    app.kubernetes.io/name: nfdt-server
    app.kubernetes.io/part-of: nfdt
spec:
  replicas: 2
  revisionHistoryLimit: 5
  minReadySeconds: 10
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: nfdt-server
  template:
    metadata:
      labels:
        app.kubernetes.io/name: nfdt-server
        app.kubernetes.io/part-of: nfdt
    spec:
      # preStop (5 s) + the server's drain deadline (NFDT_DRAIN_SECONDS, 60 s)
      # + 10 s to exit; Kubernetes sends SIGKILL after this.
      terminationGracePeriodSeconds: 75
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: nfdt-server
      containers:
        - name: nfdt-server
          image: registry.example.com/nfdt:cuda
          imagePullPolicy: IfNotPresent
          envFrom:
            - configMapRef:
                name: nfdt-config
          env:
            # Plaintext inside the cluster (token required, NetworkPolicy
            # limits who connects) so the kubelet's gRPC probes can reach it.
            - name: NFDT_ALLOW_INSECURE_REMOTE
              value: "1"
            - name: NFDT_DRAIN_SECONDS
              value: "60"
            # Prometheus text endpoint (counts and timings, no ids).
            - name: NFDT_METRICS_LISTEN
              value: "0.0.0.0:9090"
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9090
              protocol: TCP
          # Model load and warm-up: up to 5 minutes before liveness applies.
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            failureThreshold: 60
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          # Health is NOT_SERVING while the server drains; 9 x 10 s outlasts
          # the drain so liveness never kills a draining pod.
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 9
          lifecycle:
            preStop:
              exec:
                # Lets endpoints and client DNS drop this pod before SIGTERM.
                command: ["/bin/sleep", "5"]
          resources:
            requests:
              cpu: "4"
              memory: 8Gi
              nvidia.com/gpu: 1
            limits:
              memory: 16Gi
              nvidia.com/gpu: 1
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: tmp
              mountPath: /tmp
            - name: token
              mountPath: /etc/nfdt/token
              readOnly: true
            - name: tls
              mountPath: /etc/nfdt/tls
              readOnly: true
      volumes:
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
        - name: token
          secret:
            secretName: nfdt-token
            defaultMode: 288  # octal 0440
        - name: tls
          secret:
            secretName: nfdt-tls
            optional: true
            defaultMode: 288  # octal 0440
      tolerations:
        - key: nvidia.com/gpu
          operator: Exists
          effect: NoSchedule
