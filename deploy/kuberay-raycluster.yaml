# physhsi on Kubernetes with the KubeRay operator: Redis, the learner, standalone rollout actors, a
# RayCluster whose workers host Ray-placed actors, and the (opt-in) trainer Job that places them.
#
#   kubectl create secret generic physhsi-token --from-literal=token="$(openssl rand -hex 32)"
#   kubectl apply -f deploy/kuberay-raycluster.yaml -l 'physhsi/opt-in!=true'   # all but the trainer
#   kubectl patch raycluster physhsi --type json \
#     -p '[{"op": "replace", "path": "/spec/workerGroupSpecs/0/replicas", "value": 4}]'   # capacity
#
# Push the image (deploy/Dockerfile) to a registry your nodes can pull from and change `image:` below.
# Nothing is exposed outside the cluster: every Service is ClusterIP, and the NetworkPolicy at the end
# admits only physhsi pods. Reach the learner with `kubectl port-forward svc/physhsi-learner 8080`.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: physhsi-runs
  labels: {app.kubernetes.io/part-of: physhsi}
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 20Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: physhsi-redis
  labels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: redis}
spec:
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: redis}
  template:
    metadata:
      labels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: redis}
    spec:
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001}
      containers:
        - name: redis
          image: physhsi:0.1.0
          command: ["redis-server", "--bind", "0.0.0.0", "--port", "6379", "--protected-mode", "no",
                    "--save", "", "--appendonly", "no", "--dir", "/tmp"]
          ports: [{name: redis, containerPort: 6379}]
          readinessProbe:
            exec: {command: ["redis-cli", "-h", "127.0.0.1", "-p", "6379", "ping"]}
            periodSeconds: 5
          securityContext: {allowPrivilegeEscalation: false, capabilities: {drop: [ALL]}}
          resources:
            requests: {cpu: 250m, memory: 512Mi}
            limits: {memory: 2Gi}
---
apiVersion: v1
kind: Service
metadata:
  name: physhsi-redis
  labels: {app.kubernetes.io/part-of: physhsi}
spec:
  type: ClusterIP
  selector: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: redis}
  ports: [{name: redis, port: 6379, targetPort: redis}]
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: physhsi-learner
  labels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: learner}
spec:
  replicas: 1
  # One learner owns the run directory: never run two side by side during a rollout.
  strategy: {type: Recreate}
  selector:
    matchLabels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: learner}
  template:
    metadata:
      labels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: learner}
    spec:
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: learner
          image: physhsi:0.1.0
          command: ["physhsi", "learner", "--config", "/opt/physhsi/configs/cluster.yaml",
                    "--bind", "0.0.0.0", "--grpc-port", "50051", "--status-port", "8080",
                    "--redis-url", "redis://physhsi-redis:6379/0", "--run-dir", "/runs/cluster"]
          env:
            - name: PHYSHSI_TOKEN
              valueFrom: {secretKeyRef: {name: physhsi-token, key: token}}
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: status, containerPort: 8080}
          # /healthz is the one route that needs no token.
          readinessProbe:
            httpGet: {path: /healthz, port: status}
            periodSeconds: 10
          livenessProbe:
            httpGet: {path: /healthz, port: status}
            initialDelaySeconds: 60
            periodSeconds: 20
            failureThreshold: 5
          volumeMounts: [{name: runs, mountPath: /runs}]
          securityContext: {allowPrivilegeEscalation: false, capabilities: {drop: [ALL]}}
          # For a CUDA learner: image physhsi:0.1.0-cuda, a config with learner.device: cuda, and
          # limits {nvidia.com/gpu: 1} (see docs/deploy.md).
          resources:
            requests: {cpu: "4", memory: 8Gi}
            limits: {memory: 16Gi}
      volumes:
        - name: runs
          persistentVolumeClaim: {claimName: physhsi-runs}
---
apiVersion: v1
kind: Service
metadata:
  name: physhsi-learner
  labels: {app.kubernetes.io/part-of: physhsi}
spec:
  type: ClusterIP
  selector: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: learner}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
    - {name: status, port: 8080, targetPort: status}
---
# Standalone rollout actors (`physhsi actor`): each pod steps its environments, streams fragments to the
# learner and reads weights from Redis. `kubectl scale deployment physhsi-actor --replicas K`.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: physhsi-actor
  labels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: actor}
spec:
  replicas: 4
  selector:
    matchLabels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: actor}
  template:
    metadata:
      labels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: actor}
    spec:
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001}
      containers:
        - name: actor
          image: physhsi:0.1.0
          command: ["physhsi", "actor", "--config", "/opt/physhsi/configs/cluster.yaml",
                    "--learner", "physhsi-learner:50051", "--envs", "16",
                    "--redis-url", "redis://physhsi-redis:6379/0"]
          env:
            - name: PHYSHSI_TOKEN
              valueFrom: {secretKeyRef: {name: physhsi-token, key: token}}
            - {name: OMP_NUM_THREADS, value: "1"}
          securityContext: {allowPrivilegeEscalation: false, capabilities: {drop: [ALL]}}
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {cpu: "2", memory: 4Gi}
---
apiVersion: ray.io/v1
kind: RayCluster
metadata:
  name: physhsi
  labels: {app.kubernetes.io/part-of: physhsi}
spec:
  rayVersion: "2.58.0"
  enableInTreeAutoscaling: false
  headGroupSpec:
    # KubeRay creates Service physhsi-head-svc (GCS 6380, Ray client 10001) for this pod.
    serviceType: ClusterIP
    rayStartParams:
      port: "6380"
      dashboard-host: "0.0.0.0"
      # Actors go to the worker group; the head runs only the GCS and the Ray client server.
      num-cpus: "0"
      disable-usage-stats: "true"
    template:
      metadata:
        labels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: ray-head}
      spec:
        securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001}
        containers:
          - name: ray-head
            image: physhsi:0.1.0
            ports:
              - {name: gcs-server, containerPort: 6380}
              - {name: client, containerPort: 10001}
              - {name: dashboard, containerPort: 8265}
            # Explicit probes: the image has no wget and no dashboard extras for KubeRay's default ones.
            readinessProbe:
              exec: {command: ["ray", "health-check", "--address", "127.0.0.1:6380"]}
              initialDelaySeconds: 10
              periodSeconds: 10
              timeoutSeconds: 10
            livenessProbe:
              exec: {command: ["ray", "health-check", "--address", "127.0.0.1:6380"]}
              initialDelaySeconds: 30
              periodSeconds: 20
              timeoutSeconds: 10
              failureThreshold: 5
            volumeMounts: [{name: shm, mountPath: /dev/shm}]
            securityContext: {allowPrivilegeEscalation: false, capabilities: {drop: [ALL]}}
            resources:
              requests: {cpu: "1", memory: 4Gi}
              limits: {memory: 8Gi}
        volumes:
          - name: shm
            emptyDir: {medium: Memory, sizeLimit: 2Gi}
  workerGroupSpecs:
    - groupName: rollout
      replicas: 2
      minReplicas: 0
      maxReplicas: 16
      rayStartParams:
        disable-usage-stats: "true"
      template:
        metadata:
          labels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: ray-worker}
        spec:
          securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001}
          containers:
            - name: ray-worker
              image: physhsi:0.1.0
              env:
                # Ray actors inherit the worker's environment: they authenticate to the learner with it.
                - name: PHYSHSI_TOKEN
                  valueFrom: {secretKeyRef: {name: physhsi-token, key: token}}
                - {name: OMP_NUM_THREADS, value: "1"}
              # Explicit probes for the same reason as the head's (KubeRay injects any that are missing).
              readinessProbe:
                exec: {command: ["ray", "health-check", "--address", "physhsi-head-svc:6380"]}
                initialDelaySeconds: 10
                periodSeconds: 10
                timeoutSeconds: 10
              livenessProbe:
                exec: {command: ["ray", "health-check", "--address", "physhsi-head-svc:6380"]}
                initialDelaySeconds: 30
                periodSeconds: 30
                timeoutSeconds: 10
                failureThreshold: 5
              volumeMounts: [{name: shm, mountPath: /dev/shm}]
              securityContext: {allowPrivilegeEscalation: false, capabilities: {drop: [ALL]}}
              resources:
                requests: {cpu: "8", memory: 8Gi}
                limits: {cpu: "8", memory: 16Gi}
          volumes:
            - name: shm
              emptyDir: {medium: Memory, sizeLimit: 4Gi}
---
# The job driver: attaches to the learner and places actors on the RayCluster's workers. Opt-in until
# `physhsi train --learner` lands (today `physhsi train` starts a learner of its own); skip it with
#   kubectl apply -f deploy/kuberay-raycluster.yaml -l 'physhsi/opt-in!=true'
apiVersion: batch/v1
kind: Job
metadata:
  name: physhsi-trainer
  labels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: trainer, physhsi/opt-in: "true"}
spec:
  backoffLimit: 2
  template:
    metadata:
      labels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: trainer}
    spec:
      restartPolicy: OnFailure
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      # Shares the ReadWriteOnce run volume, so it must land on the learner's node.
      affinity:
        podAffinity:
          requiredDuringSchedulingIgnoredDuringExecution:
            - labelSelector:
                matchLabels: {app.kubernetes.io/part-of: physhsi, app.kubernetes.io/component: learner}
              topologyKey: kubernetes.io/hostname
      containers:
        - name: trainer
          image: physhsi:0.1.0
          command: ["physhsi", "train", "--config", "/opt/physhsi/configs/cluster.yaml",
                    "--ray-address", "ray://physhsi-head-svc:10001",
                    "--redis-url", "redis://physhsi-redis:6379/0", "--run-dir", "/runs/cluster",
                    "--learner", "physhsi-learner:50051", "--actors", "8"]
          env:
            - name: PHYSHSI_TOKEN
              valueFrom: {secretKeyRef: {name: physhsi-token, key: token}}
          volumeMounts: [{name: runs, mountPath: /runs}]
          securityContext: {allowPrivilegeEscalation: false, capabilities: {drop: [ALL]}}
          resources:
            requests: {cpu: 500m, memory: 2Gi}
            limits: {memory: 4Gi}
      volumes:
        - name: runs
          persistentVolumeClaim: {claimName: physhsi-runs}
---
# Only physhsi pods may connect to physhsi pods (needs a CNI that enforces NetworkPolicy).
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: physhsi-internal
  labels: {app.kubernetes.io/part-of: physhsi}
spec:
  podSelector:
    matchLabels: {app.kubernetes.io/part-of: physhsi}
  policyTypes: [Ingress]
  ingress:
    - from:
        - podSelector:
            matchLabels: {app.kubernetes.io/part-of: physhsi}
