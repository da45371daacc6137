openapi: 3.1.0
info:
  title: gaitd
  version: 0.1.0
  summary: Natural gaits of a planar spring-mass quadruped as periodic orbits.
  description: |
    The gaits of the planar quadrupedal SLIP (Ding & Gan, RA-L 2024): ask for
    a gait at an apex speed on a model and get its periodic orbit (22
    numbers in the reference layout), its branch, symmetries, Floquet
    multipliers, timing, and a sampled trajectory.

    A model is content-addressed: its id is the first 16 hex digits of the
    SHA-256 of its canonical parameter JSON. The first request on a model
    computes its atlas (every branch found by continuation from the in-place
    hop; seconds to minutes), so it answers 202 with a job to poll; later
    requests are answered from the store.

    A model is given either in its own units (`model`: dimensionless
    parameters, with `speed` in sqrt(g L)) or as a robot in SI units
    (`robot`, with `speed_m_per_s` in m/s). A robot is converted to its
    dimensionless model, so a robot and a `model` request with the same
    parameters share the stored atlas and orbits; the answers to a robot's
    request add the SI figures and carry the robot's scaling (`mass_kg`,
    `leg_length_m`, `gravity`) in their links, so that the job, the orbit
    and the trajectory they lead to are in SI units too.

    The two-parameter view: a bifurcation point of a model's atlas (its
    label, A-G or such as D2) followed as one model parameter varies over an
    interval gives the curve(s) of its speed (`POST
    /v1/models/{model_id}/loci`): a job like a gait's, cached by model and
    request.

    A model's whole atlas can also be asked for by itself (`POST
    /v1/models`, with the model as for a gait): the model at once when its
    atlas is stored, else a job of kind `atlas` whose progress is the
    atlas's, for a viewer that shows it.

    Every error is an RFC 9457 problem document (`application/problem+json`)
    whose `detail` names the offending field and the allowed values.
  license:
    name: MIT
servers:
  - url: http://127.0.0.1:8080
tags:
  - name: gaits
  - name: jobs
  - name: models
  - name: loci
  - name: designs
  - name: maps
  - name: sweeps
  - name: orbits
  - name: operations
paths:
  /:
    get:
      tags: [operations]
      operationId: viewer
      summary: "The browser viewer (HTML): bifurcation diagram, gait animation, footfalls and forces."
      responses:
        "200":
          description: The page; its script and style sheet are compiled into the binary.
          content:
            text/html:
              schema: { type: string }
  /viewer/app.js:
    get:
      tags: [operations]
      operationId: viewerScript
      summary: The viewer's script (an ES module).
      responses:
        "200":
          description: The script.
          content:
            text/javascript:
              schema: { type: string }
  /viewer/style.css:
    get:
      tags: [operations]
      operationId: viewerStyle
      summary: The viewer's style sheet.
      responses:
        "200":
          description: The style sheet.
          content:
            text/css:
              schema: { type: string }
  /healthz:
    get:
      tags: [operations]
      operationId: healthz
      summary: Liveness, with a database that answers.
      responses:
        "200":
          description: Up.
          content:
            application/json:
              schema:
                type: object
                required: [status, version]
                properties:
                  status: { type: string, const: ok }
                  version: { type: string }
        "500": { $ref: "#/components/responses/Internal" }
  /readyz:
    get:
      tags: [operations]
      operationId: readyz
      summary: "Readiness: the database takes writes, the job runner takes jobs, the queue has room."
      description: |
        200 when ready, 503 (with `Retry-After`) when not; the body says
        which part fails. Liveness (`/healthz`) can hold while readiness
        fails, e.g. on a database that refuses writes: cached answers are
        still served, new work is not.
      responses:
        "200":
          description: Ready.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Readiness" }
        "503":
          description: Not ready, as a problem document (`/problems/not-ready`) with the readiness fields as extension members.
          headers:
            Retry-After: { schema: { type: integer } }
          content:
            application/problem+json:
              schema:
                allOf:
                  - { $ref: "#/components/schemas/Readiness" }
                  - type: object
                    required: [type, title, status, detail]
                    properties:
                      type: { type: string }
                      title: { type: string }
                      status: { type: integer, const: 503 }
                      detail: { type: string }
  /metrics:
    get:
      tags: [operations]
      operationId: metrics
      summary: Prometheus metrics.
      description: |
        Text exposition format 0.0.4. Among others:
        `gaitd_http_requests_total{method,route,status}`,
        `gaitd_http_request_duration_seconds` (histogram),
        `gaitd_job_queue_depth`, `gaitd_jobs_running`,
        `gaitd_jobs_total{outcome}`, `gaitd_orbits_cached`,
        `gaitd_solve_seconds`, `gaitd_atlas_seconds` and
        `gaitd_locus_seconds` (histograms).
      responses:
        "200":
          description: The metrics.
          content:
            text/plain:
              schema: { type: string }
  /openapi.yaml:
    get:
      tags: [operations]
      operationId: openapi
      summary: This document.
      responses:
        "200":
          description: The OpenAPI description of the service.
          content:
            application/yaml:
              schema: { type: object, description: This document (YAML text; an OpenAPI object once parsed). }
  /v1/gaits:
    post:
      tags: [gaits]
      operationId: requestGait
      security: [{}, {bearer: []}]
      summary: The orbit of a gait at an apex speed on a model.
      description: |
        Either `model` with `speed` (the model's units), or `robot` with
        `speed_m_per_s` (SI units); never `model` and `robot` together, nor
        a speed field of the other kind (422, `/problems/conflicting-fields`,
        with `fields` naming them).

        200 with the orbit when it is in the store. Otherwise 202 with a job
        (and a `Location` header) that computes it; identical requests in
        flight share one job. 422 when the model's atlas is known and the
        gait does not exist at that speed: the problem's `intervals` lists
        the speed intervals where it does (and, for a robot,
        `intervals_m_per_s` the same in m/s).

        For a robot, the 200 and 202 bodies add `robot` (the robot, with
        its defaults), `parameters_used` (its dimensionless model) and `si`
        (SI figures), and their links (and the `Location`) carry the
        robot's scaling as query parameters: the job's `result`, the
        orbit's `self` and its `trajectory` then answer in SI units.

        With `Prefer: wait=N` (RFC 7240) a request that needs a job waits
        up to N seconds (at most 10) for it: if the job ends by then, the
        answer is what the same request gets afterwards (the 200 with the
        orbit, or the 422 of an absent gait), else the usual 202; both
        carry `Preference-Applied: wait=N` (N capped). An invalid `Prefer`
        is ignored.
      parameters:
        - name: Prefer
          in: header
          required: false
          description: |
            RFC 7240 preferences; `wait=N` (delta-seconds, capped at 10) is
            honoured, others and invalid values are ignored.
          schema: { type: string }
          example: wait=5
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/GaitRequest" }
            examples:
              model:
                summary: A model in its own units.
                value: { model: { k: 10, lb: 0.5 }, gait: BG, speed: 5.0 }
              robot:
                summary: A 12 kg robot with 0.3 m legs, at 8.6 m/s.
                value:
                  robot:
                    mass_kg: 12
                    leg_length_m: 0.3
                    leg_stiffness_n_per_m: 3924
                    pitch_inertia_kg_m2: 2.16
                    com_from_hind_hip_m: 0.15
                    swing_frequency_hz: 4.07
                  gait: BG
                  speed_m_per_s: 8.6
      responses:
        "200":
          description: |
            The answer, from the store: every admissible orbit of the gait
            at the speed (on different branches, on the symmetry images of
            a branch, or past a fold), most stable first, under `orbits`;
            the first one's fields also at the top level. Also the answer
            of a job that ended within a `Prefer: wait`.
          headers:
            Preference-Applied:
              $ref: "#/components/headers/PreferenceApplied"
          content:
            application/json:
              schema:
                allOf:
                  - { $ref: "#/components/schemas/Orbit" }
                  - type: object
                    required: [orbits]
                    properties:
                      orbits:
                        type: array
                        minItems: 1
                        items: { $ref: "#/components/schemas/Orbit" }
        "202":
          description: |
            A job computes the orbit; poll the `Location`. On a model
            without an atlas it answers from the atlas of the gait's
            subspace (cheaper, same orbits); the model's whole atlas
            follows in the background (the model shows `computing`),
            and once stored it links the answer to its branch
            (`branch_id`, until then null).
          headers:
            Location:
              description: |
                The job, `/v1/jobs/{id}`; for a robot with its scaling,
                `/v1/jobs/{id}?mass_kg=..&leg_length_m=..&gravity=..`.
              schema: { type: string }
            Preference-Applied:
              $ref: "#/components/headers/PreferenceApplied"
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422":
          description: |
            The gait does not exist at this speed (`/problems/gait-absent`,
            see the GaitAbsent response), fields were given that do not
            go together (`/problems/conflicting-fields`), or a value is
            wrong given the others (`/problems/inconsistent-input`: a
            model parameter whose derived quantities are not finite, such
            as k = 1e308 with 2k = inf; a robot whose fields give no valid
            model; a speed in m/s outside [0, 20] sqrt(g L) for the robot).
          content:
            application/problem+json:
              schema: { $ref: "#/components/schemas/Problem" }
              examples:
                absent:
                  value:
                    type: /problems/gait-absent
                    title: Gait does not exist at this speed
                    status: 422
                    detail: "gait HG does not exist at 13.7241 m/s (apex speed 8) for this robot; it exists for [7.8914, 10.6362] m/s (apex speed [4.6000, 6.2000])"
                    field: speed_m_per_s
                    intervals: [[4.6, 6.2]]
                    intervals_m_per_s: [[7.8914, 10.6362]]
                conflict:
                  value:
                    type: /problems/conflicting-fields
                    title: Conflicting fields
                    status: 422
                    detail: "give either `model` (dimensionless parameters) or `robot` (SI units), not both"
                    fields: [model, robot]
        "401": { $ref: "#/components/responses/Unauthorized" }
        "429": { $ref: "#/components/responses/RateLimited" }
        "500": { $ref: "#/components/responses/Internal" }
        "503": { $ref: "#/components/responses/Timeout" }
  /v1/jobs/{id}:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      tags: [jobs]
      operationId: getJob
      summary: A job's status, progress and result link.
      description: |
        A job is a gait job (`kind: gait`, from `POST /v1/gaits`; its
        result is `result_orbit`), a locus job (`kind: locus`, from `POST
        /v1/models/{model_id}/loci`; its result is `result_locus`) or an
        atlas job (`kind: atlas`, from `POST /v1/models`; no result member,
        its result is the model) or a design job (`kind: design`, from
        `POST /v1/designs`; its result is `result_design`). `links.result` leads to the result once
        the job succeeded.


        With a scaling (`mass_kg` and `leg_length_m`, as in the `Location`
        of a robot's request) the job is shown in SI units: `si` gives its
        speed in m/s, the `self` and `result` links keep the scaling, and
        the problem of a job that found its gait absent gives the speeds in
        m/s too (`intervals_m_per_s`, `field: speed_m_per_s`). An atlas
        job has no `si`, but its `self` and `result` links keep the
        scaling. A locus job ignores a scaling.
      parameters:
        - $ref: "#/components/parameters/MassKg"
        - $ref: "#/components/parameters/LegLengthM"
        - $ref: "#/components/parameters/Gravity"
      responses:
        "200":
          description: The job.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "422": { $ref: "#/components/responses/Inconsistent" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/jobs/{id}/cancel:
    parameters:
      - $ref: "#/components/parameters/JobId"
    post:
      tags: [jobs]
      operationId: cancelJob
      security: [{}, {bearer: []}]
      summary: Cancels a job.
      description: |
        A queued job is cancelled at once (200). A running one is asked to
        stop (202, `cancel_requested: true`) and becomes `cancelled` at the
        computation's next check. A job cancelled before answers 200; one
        that succeeded or failed answers 409. The job is not deleted: it
        stays readable, as `cancelled`, for every request that shares it
        (a job on a model that never got an atlas is deleted with the
        model row after the retention, `--job-retention-hours`).
      responses:
        "200":
          description: The job, cancelled.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "202":
          description: The job, asked to stop.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "429": { $ref: "#/components/responses/RateLimited" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/models:
    post:
      tags: [models]
      operationId: computeAtlas
      security: [{}, {bearer: []}]
      summary: A model's whole atlas, computed as a job or found in the store.
      description: |
        The model is given as to `POST /v1/gaits`: `model` (dimensionless
        parameters), `robot` (SI units), or neither (the reference model);
        never `model` and `robot` together (422,
        `/problems/conflicting-fields`, with `fields` naming them). Field
        problems are those of `POST /v1/gaits`, named `model.NAME` or
        `robot.NAME`.

        200 with the model (as `GET /v1/models/{model_id}` gives it,
        `atlas.status: ready`) when its whole atlas is in the store; for a
        robot with its SI figures (`si`) and its scaling in the `self`
        link, as `GET` with `mass_kg`, `leg_length_m` and `gravity` gives
        it. Otherwise 202 with a job (`kind: atlas`, and a `Location`
        header) that computes and stores the atlas (or takes the one
        another request is computing); identical requests in flight share
        one job. Once it succeeded the job's `links.result` is the model.
        422 at once when the model's atlas could not be computed before.

        With `Prefer: wait=N` (RFC 7240) a request that needs a job waits
        up to N seconds (at most 10) for it: if the job ends by then, the
        answer is what the same request gets afterwards (the 200 with the
        model, or the 422 of a failed atlas), else the usual 202; both
        carry `Preference-Applied: wait=N` (N capped).
      parameters:
        - name: Prefer
          in: header
          required: false
          description: |
            RFC 7240 preferences; `wait=N` (delta-seconds, capped at 10) is
            honoured, others and invalid values are ignored.
          schema: { type: string }
          example: wait=5
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/AtlasRequest" }
            examples:
              model:
                summary: A model in its own units.
                value: { model: { k: 10, lb: 0.5 } }
              robot:
                summary: A 12 kg robot with 0.3 m legs.
                value:
                  robot:
                    mass_kg: 12
                    leg_length_m: 0.3
                    leg_stiffness_n_per_m: 3924
                    pitch_inertia_kg_m2: 2.16
                    com_from_hind_hip_m: 0.15
                    swing_frequency_hz: 4.07
      responses:
        "200":
          description: |
            The model, its whole atlas in the store (also the answer of a
            job that ended within a `Prefer: wait`).
          headers:
            Preference-Applied:
              $ref: "#/components/headers/PreferenceApplied"
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Model" }
        "202":
          description: A job computes the model's atlas; poll the `Location`.
          headers:
            Location:
              description: |
                The job, `/v1/jobs/{id}`; for a robot with its scaling,
                `/v1/jobs/{id}?mass_kg=..&leg_length_m=..&gravity=..`.
              schema: { type: string }
            Preference-Applied:
              $ref: "#/components/headers/PreferenceApplied"
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422":
          description: |
            The model's atlas could not be computed
            (`/problems/computation-failed`, the cause in `detail`: a
            stored failure, or the job's within a `Prefer: wait`), fields were given that do not go together
            (`/problems/conflicting-fields`), or a value is wrong given
            the others (`/problems/inconsistent-input`: a model parameter
            whose derived quantities are not finite; a robot whose fields
            give no valid model).
          content:
            application/problem+json:
              schema: { $ref: "#/components/schemas/Problem" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "429": { $ref: "#/components/responses/RateLimited" }
        "500": { $ref: "#/components/responses/Internal" }
        "503": { $ref: "#/components/responses/Timeout" }
  /v1/models/{model_id}:
    parameters:
      - $ref: "#/components/parameters/ModelId"
    get:
      tags: [models]
      operationId: getModel
      summary: A model's parameters, the status of its atlas and which gait exists at which speeds.
      description: |
        Once the atlas is ready, `atlas.gaits` gives, for every gait it has,
        the apex speed intervals where the gait exists (over all branches,
        merged; clipped to the forward window, apex speed >= 0, with no
        zero-width entry: every interval has 0 <= from < to). With a
        scaling (`mass_kg` and `leg_length_m`) `si` gives
        the same intervals in m/s, and the `self` link keeps the scaling.
      parameters:
        - $ref: "#/components/parameters/MassKg"
        - $ref: "#/components/parameters/LegLengthM"
        - $ref: "#/components/parameters/Gravity"
      responses:
        "200":
          description: The model.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Model" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "422": { $ref: "#/components/responses/Inconsistent" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/models/{model_id}/branches:
    parameters:
      - $ref: "#/components/parameters/ModelId"
    get:
      tags: [models]
      operationId: listBranches
      summary: The branches of a model's atlas (empty until it is computed).
      responses:
        "200":
          description: The branches, in atlas order.
          content:
            application/json:
              schema:
                type: object
                required: [model_id, branches]
                properties:
                  model_id: { type: string }
                  branches:
                    type: array
                    items: { $ref: "#/components/schemas/BranchSummary" }
        "404": { $ref: "#/components/responses/NotFound" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/models/{model_id}/bifurcations:
    parameters:
      - $ref: "#/components/parameters/ModelId"
    get:
      tags: [models]
      operationId: listBifurcations
      summary: The bifurcation points of a model's atlas.
      responses:
        "200":
          description: The bifurcations.
          content:
            application/json:
              schema:
                type: object
                required: [model_id, bifurcations]
                properties:
                  model_id: { type: string }
                  bifurcations:
                    type: array
                    items: { $ref: "#/components/schemas/Bifurcation" }
        "404": { $ref: "#/components/responses/NotFound" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/models/{model_id}/loci:
    parameters:
      - $ref: "#/components/parameters/ModelId"
    post:
      tags: [loci]
      operationId: requestLocus
      security: [{}, {bearer: []}]
      summary: A bifurcation point of the model's atlas followed over a model parameter.
      description: |
        The two-parameter view: the point `point` of the model's atlas is
        followed as `parameter` goes over [`from`, `to`] (which must contain
        the model's value of it, where the point is known), with points
        every `step`, giving the curve(s) of its apex speed
        (`gaitd::locus::follow`). A is followed as the two left/right
        pitchforks of the bounding family that meet at lb = 0.5, so it
        gives two curves.

        200 with the locus when it is in the store (the key is the model
        and the normalised request: upper-case point, the parameter's
        field name, from, to and the step, the default made explicit).
        Otherwise 202 with a job (and a `Location` header) that makes sure
        the model's atlas is there (the stored one, or computed and stored
        as for a gait: the first half of the job's progress) and follows
        the point; identical requests in flight share one job, which
        `POST /v1/jobs/{id}/cancel` cancels. 422 when the model's atlas is known
        and has no such point (`/problems/unknown-point`, `labels` lists
        its points); before the atlas is known the job fails with that
        problem.

        The model must exist: it is created by the first gait or atlas
        request on it (`POST /v1/gaits`, `POST /v1/models`; its id is in
        the answer's `model_id`).
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/LocusRequest" }
            example: { point: A, parameter: lb, from: 0.45, to: 0.55, step: 0.005 }
      responses:
        "200":
          description: The locus, from the store.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/LocusResult" }
        "202":
          description: A job follows the point; poll the `Location`.
          headers:
            Location:
              description: The job, `/v1/jobs/{id}`.
              schema: { type: string }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400":
          description: |
            The request is malformed, or a field is out of range: `field`
            names it and `allowed` what it accepts. An interval that does
            not contain the model's value names the end to move (`field`)
            and both (`fields: [from, to]`).
          content:
            application/problem+json:
              schema: { $ref: "#/components/schemas/Problem" }
              examples:
                parameter:
                  value:
                    type: /problems/invalid-input
                    title: Invalid input
                    status: 400
                    detail: "`parameter` = `colour` is not a model parameter"
                    field: parameter
                    allowed: "one of leg_stiffness (k), swing_stiffness (ks), pitch_inertia (J), leg_length (l), com_from_hind_hip (lb), stiffness_ratio (kr)"
                interval:
                  value:
                    type: /problems/invalid-input
                    title: Invalid input
                    status: 400
                    detail: "`from` = 0.51 is above the model's com_from_hind_hip = 0.5: the interval must contain it, where the point is known"
                    field: from
                    fields: [from, to]
                    allowed: "<= 0.5 (the model's com_from_hind_hip) and finite and in (0, 1)"
                step:
                  value:
                    type: /problems/invalid-input
                    title: Invalid input
                    status: 400
                    detail: "`step` = 0.00001 gives 2000 points over [0.49, 0.51]"
                    field: step
                    fields: [from, to, step]
                    allowed: "> 0 and >= 0.00005 (at most 400 points over [0.49, 0.51])"
        "404": { $ref: "#/components/responses/NotFound" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422": { $ref: "#/components/responses/UnknownPoint" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "429": { $ref: "#/components/responses/RateLimited" }
        "500": { $ref: "#/components/responses/Internal" }
        "503": { $ref: "#/components/responses/Timeout" }
    get:
      tags: [loci]
      operationId: listLoci
      summary: The cached loci of a model (without their curves), oldest first.
      responses:
        "200":
          description: The loci.
          content:
            application/json:
              schema:
                type: object
                required: [model_id, loci]
                properties:
                  model_id: { type: string }
                  loci:
                    type: array
                    items: { $ref: "#/components/schemas/LocusSummary" }
        "404": { $ref: "#/components/responses/NotFound" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/models/{model_id}/loci/{locus_id}:
    parameters:
      - $ref: "#/components/parameters/ModelId"
      - name: locus_id
        in: path
        required: true
        description: Locus id (from the list, or a locus job's `result_locus`).
        schema: { type: integer, format: int64 }
    get:
      tags: [loci]
      operationId: getLocus
      summary: A cached locus with its curves.
      responses:
        "200":
          description: The locus.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/LocusResult" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/designs:
    post:
      tags: [designs]
      operationId: requestDesign
      security: [{}, {bearer: []}]
      summary: The model (or robot) nearest to the given one on which a gait exists at a speed.
      description: |
        "Which design has this gait at this speed": the model is given as
        for `POST /v1/gaits` (`model` with `speed`, or `robot` with
        `speed_m_per_s`), with `free`, the parameters the design may
        change and their bounds (the robot's SI fields with a robot,
        model parameters without). The design is the admissible one
        nearest to the given model in the relative change of the free
        parameters (the Euclidean norm of each change over its scale) on
        which the gait exists at the speed, at least `min_margin` (or
        `min_margin_m_per_s`) inside its speed interval; it is verified
        by a plain solve on the returned model. When no design within the
        bounds has the gait, the answer says so (`outcome: none`), with
        the best design reached and the bound that stopped the search
        (`reason`, `bounds_reached`, as given in the request).
        `objective` asks for the nearest stable design or the smallest
        spectral radius instead.

        200 with the design when it is in the store (the key is the model
        and the normalised request). Otherwise 202 with a job (and a
        `Location` header) whose progress counts the atlases computed;
        identical requests in flight share one job, which `POST
        /v1/jobs/{id}/cancel` cancels; once it succeeded its
        `result_design` is the design's id. With `Prefer: wait=N` (at
        most 10) the answer is the 200 if the job ends by then.
      parameters:
        - name: Prefer
          in: header
          required: false
          description: RFC 7240 preferences; `wait=N` (capped at 10) is honoured.
          schema: { type: string }
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/DesignRequest" }
            examples:
              robot:
                summary: The README's robot, bounding at 2 m/s, pitch inertia free.
                value:
                  robot:
                    mass_kg: 12
                    leg_length_m: 0.3
                    leg_stiffness_n_per_m: 3924
                    pitch_inertia_kg_m2: 2.16
                    com_from_hind_hip_m: 0.15
                    swing_frequency_hz: 4.07
                  gait: BG
                  speed_m_per_s: 2
                  free: { pitch_inertia_kg_m2: [0.05, 2.16] }
              model:
                summary: A model, pitch inertia free.
                value: { model: {}, gait: BG, speed: 3, free: { pitch_inertia: [0.5, 2] } }
      responses:
        "200":
          description: "The design, from the store (or a job that ended within a `Prefer: wait`)."
          headers:
            Preference-Applied:
              $ref: "#/components/headers/PreferenceApplied"
          content:
            application/json:
              schema: { $ref: "#/components/schemas/DesignResult" }
        "202":
          description: A job computes the design; poll the `Location`.
          headers:
            Location:
              description: The job, `/v1/jobs/{id}`.
              schema: { type: string }
            Preference-Applied:
              $ref: "#/components/headers/PreferenceApplied"
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422": { $ref: "#/components/responses/Inconsistent" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "429": { $ref: "#/components/responses/RateLimited" }
        "500": { $ref: "#/components/responses/Internal" }
        "503": { $ref: "#/components/responses/Timeout" }
  /v1/designs/{design_id}:
    parameters:
      - name: design_id
        in: path
        required: true
        description: "Design id (a design job's `result_design`); any other text is not found (404)."
        schema: { type: string }
    get:
      tags: [designs]
      operationId: getDesign
      summary: A cached design.
      responses:
        "200":
          description: The design.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/DesignResult" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/maps:
    post:
      tags: [maps]
      operationId: requestMap
      security: [{}, {bearer: []}]
      summary: Where each gait exists as one or two parameters of a model (or robot) vary.
      description: |
        The existence map: the model is given as for `POST /v1/models`
        (`model`, `robot` or neither); `axes` samples one or two of its
        parameters on a grid (`[min, max, samples]`, 2-64 samples an
        axis, at most 256 models; the robot's SI fields with a robot,
        model parameters without). Each grid point's atlas gives every
        gait's apex speed intervals (in m/s with a robot), each end
        located (a fold's speed, not the slowest sampled orbit), what it
        is, and its exact derivative in each axis where that end is
        differentiated (`gaitd::map`). `gait` maps one gait alone, on its
        targeted atlases (much cheaper). A grid point whose model is
        invalid or whose atlas fails keeps its `error`.

        200 with the map when it is in the store; otherwise 202 with a job
        (and a `Location`) whose progress counts the grid points; once it
        succeeded its `result_map` is the map's id. `Prefer: wait=N` (at
        most 10) answers the 200 if the job ends by then.
      parameters:
        - name: Prefer
          in: header
          required: false
          description: RFC 7240 preferences; `wait=N` (capped at 10) is honoured.
          schema: { type: string }
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/MapRequest" }
            example: { model: {}, axes: { pitch_inertia: [1.9, 2.1, 3] } }
      responses:
        "200":
          description: "The map, from the store (or a job that ended within a `Prefer: wait`)."
          headers:
            Preference-Applied:
              $ref: "#/components/headers/PreferenceApplied"
          content:
            application/json:
              schema: { $ref: "#/components/schemas/MapResult" }
        "202":
          description: A job computes the map; poll the `Location`.
          headers:
            Location:
              description: The job, `/v1/jobs/{id}`.
              schema: { type: string }
            Preference-Applied:
              $ref: "#/components/headers/PreferenceApplied"
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422": { $ref: "#/components/responses/Inconsistent" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "429": { $ref: "#/components/responses/RateLimited" }
        "500": { $ref: "#/components/responses/Internal" }
        "503": { $ref: "#/components/responses/Timeout" }
  /v1/maps/{map_id}:
    parameters:
      - name: map_id
        in: path
        required: true
        description: "Map id (a map job's `result_map`); any other text is not found (404)."
        schema: { type: string }
    get:
      tags: [maps]
      operationId: getMap
      summary: A cached map, as JSON or CSV.
      parameters:
        - name: format
          in: query
          required: false
          description: |
            `json` (default) or `csv`: one row per (grid point, gait,
            interval): the axis values, gait, lower_speed, lower_kind,
            upper_speed, upper_kind, d_lower_d_AXIS, d_upper_d_AXIS, error.
          schema: { type: string, enum: [json, csv] }
      responses:
        "200":
          description: The map.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/MapResult" }
            text/csv:
              schema: { type: string }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/sweeps:
    post:
      tags: [sweeps]
      operationId: requestSweep
      security: [{}, {bearer: []}]
      summary: The atlases of many models around a base model, as one table.
      description: |
        A design sweep: the base model is given as for `POST /v1/models`
        (`model`, or the reference model without one), and the points
        either as a `grid` (`{"name": [min, max, samples]}` over any model
        parameters by name or symbol, every combination; one sample is
        `min`) or as a list of `points` (objects of parameters that
        replace the base's). At most 4096 points, each a valid model (a
        refusal names the field, e.g. `grid (point 3).leg_stiffness`).

        Each point is an atlas job on the job queue (on PostgreSQL, the
        queue every replica takes work from); a model whose row is kept
        from an earlier atlas job or sweep needs none. Sweep points do not
        count in the job queue's bound: at most 8192 are queued or running
        at once (`/problems/sweeps-busy`, 429), one per replica computes
        at a time, and they wait behind every other job.

        The same points again (by a grid or a list) are the same sweep:
        the answer shows it, and queues again its points that have no row
        and no job (cancelled ones). 202 with `Location` while a point is
        queued or running, else 200.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/SweepRequest" }
            example: { model: {}, grid: { pitch_inertia: [1.9, 2.1, 3] } }
      responses:
        "200":
          description: The sweep, every point finished.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Sweep" }
        "202":
          description: The sweep, some points still queued or running; poll the `Location`.
          headers:
            Location:
              description: The sweep, `/v1/sweeps/{id}`.
              schema: { type: string }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Sweep" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "409": { $ref: "#/components/responses/Conflict" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422": { $ref: "#/components/responses/Inconsistent" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "429": { $ref: "#/components/responses/RateLimited" }
        "500": { $ref: "#/components/responses/Internal" }
        "503": { $ref: "#/components/responses/Timeout" }
  /v1/sweeps/{sweep_id}:
    parameters:
      - name: sweep_id
        in: path
        required: true
        description: "Sweep id (from `POST /v1/sweeps`); any other text is not found (404)."
        schema: { type: string }
    get:
      tags: [sweeps]
      operationId: getSweep
      summary: A sweep's progress and its table so far, as JSON or CSV.
      parameters:
        - name: format
          in: query
          required: false
          description: |
            `json` (default) or `csv`: one row per (finished point, gait,
            interval): point, k, ks, J, l, lb, kr, gait, speed_lo,
            speed_hi, stable_speeds (`lo-hi` runs joined by `;`),
            least_spectral_radius, bifurcations (`label:speed` joined by
            `;`), error. A point with no gait (or a failed one) has one row
            with the gait empty.
          schema: { type: string, enum: [json, csv] }
      responses:
        "200":
          description: The sweep.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Sweep" }
            text/csv:
              schema: { type: string }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/sweeps/{sweep_id}/cancel:
    parameters:
      - name: sweep_id
        in: path
        required: true
        description: "Sweep id; any other text is not found (404)."
        schema: { type: string }
    post:
      tags: [sweeps]
      operationId: cancelSweep
      security: [{}, {bearer: []}]
      summary: Cancels every point of the sweep still queued or running.
      description: |
        A point that another sweep shares (the same model, its job in
        flight) is cancelled for both. Finished points keep their rows;
        `POST /v1/sweeps` with the same points queues the cancelled ones
        again.
      responses:
        "200":
          description: The sweep after the cancel.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Sweep" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "429": { $ref: "#/components/responses/RateLimited" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/branches/{id}:
    parameters:
      - name: id
        in: path
        required: true
        description: Branch id (from a branch list or an orbit's links).
        schema: { type: integer, format: int64 }
    get:
      tags: [models]
      operationId: getBranch
      summary: A branch with its orbits in continuation order.
      responses:
        "200":
          description: The branch.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Branch" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/orbits/{id}:
    parameters:
      - $ref: "#/components/parameters/OrbitId"
      - $ref: "#/components/parameters/MassKg"
      - $ref: "#/components/parameters/LegLengthM"
      - $ref: "#/components/parameters/Gravity"
    get:
      tags: [orbits]
      operationId: getOrbit
      summary: An orbit with its symmetries, multipliers and timing summary.
      description: |
        The timing summary is dimensionless unless `mass_kg` and
        `leg_length_m` are given (then SI; `gravity` defaults to 9.81);
        with them the orbit also gets `si` (period and speeds in SI units)
        and `self` and `trajectory` links that keep the scaling.
        `parameters_used` are the parameters of the orbit's model.
      responses:
        "200":
          description: The orbit.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/OrbitDetails" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "422": { $ref: "#/components/responses/ComputationFailed" }
        "500": { $ref: "#/components/responses/Internal" }
  /v1/orbits/{id}/trajectory:
    parameters:
      - $ref: "#/components/parameters/OrbitId"
      - name: rate_hz
        in: query
        description: |
          Samples per time unit (per second with a scaling, else per
          sqrt(l0/g)); finite, in (0, 10000]. rate_hz * strides * period
          may give at most 50000 samples.
        schema: { type: number, default: 500, exclusiveMinimum: 0, maximum: 10000 }
      - name: strides
        in: query
        description: Consecutive strides to sample (1 with `loop=true`).
        schema: { type: integer, default: 1, minimum: 1, maximum: 100 }
      - name: grid
        in: query
        description: |
          Where the samples lie, with D = strides * period and r = rate_hz
          (both in the output time unit). `uniform`: n = floor(D r)
          intervals of D / n (at least 1 / r, dividing D evenly), n + 1
          samples at t_j = j D / n, both ends included (the last sample is
          the integrated end of the last stride). `exact`: samples at
          exactly t_k = k / r from the apex, for every k >= 0 with t_k < D
          (the last one strictly before the end; a 500 Hz clock is
          t = 0, 0.002, 0.004, ... s).
        schema: { type: string, enum: [uniform, exact], default: uniform }
      - name: loop
        in: query
        description: |
          `true`: one stride without its endpoint, to be repeated. On the
          uniform grid n = floor(T r) samples at t_j = j T / n, j < n, so
          the spacing T / n holds across the seam too; on the exact grid
          t_k = k / r < T, and the last sample is followed by the repeat of
          the first after `wrap_interval` = T - t_last, in (0, 1 / r].
          Needs `strides` 1 (or left out).
        schema: { type: boolean, default: false }
      - name: format
        in: query
        description: |
          `json` (columns, rows, events and metadata), `csv` (the samples)
          or `events.csv` (the events table alone: a header
          `leg,kind,stride,time [unit],phase [1]`, then one touchdown or
          liftoff per line, 8 a stride; not limited by the sample count),
          or a format pipelines read (rendered whole, never streamed; legs
          in the robot order LF = FL, RF = FR, LH = BL, RH = BR):

          - `npz` (`application/zip`): a numpy archive as `numpy.savez`
            writes it (entries stored): one little-endian float64 array
            of shape (n,) per column, named by the column (`t`, `x`,
            `alpha_BL`, ...; characters other than letters, digits and `_`
            become `_`), and `metadata`, a 0-d unicode array holding JSON:
            `columns` (name, unit, key), `samples`, `rate_hz`,
            `sample_interval`, `period`, `strides`, `grid`, `loop`,
            `wrap_interval`, `stride_displacement`, `scaled`, `time_unit`,
            `gait`, `orbit_id`, `model_id`, `events`. Read with
            `z = numpy.load(f)`, `json.loads(str(z["metadata"]))`.
          - `amp` (`application/json`): an AMP motion file (legged_gym /
            Isaac Gym): `LoopMode` "Wrap", `FrameDuration` (the sample
            interval), `EnableCycleOffsetPosition`,
            `EnableCycleOffsetRotation`, `MotionWeight` 1, `Frames`, and
            `gaitd` (every frame entry's name and unit, legs, joints,
            gait, orbit, model). A loop: `loop` defaults to true and false
            is a 422. World x forward, y left, z up; a frame is: root
            position (x, 0, height), root rotation quaternion (x, y, z, w)
            = (0, sin(-phi/2), 0, cos(-phi/2)), joint positions (8: legs
            LF, RF, LH, RH, hip then knee), toe positions relative to the
            root in the body frame (3 a leg, lateral 0), root linear
            velocity in the body frame (3), root angular velocity (0,
            -dphi, 0), joint velocities (8), toe velocities (the rates of
            the body-frame toe positions, 3 a leg): 53 numbers. The
            joints are the two-link hip and knee angles when the
            trajectory has those columns, else the SLIP leg's angle to
            the torso (`alpha`, the "hip", rad) and its length
            (`length`, a prismatic "knee", m).
          - `mcap` (`application/octet-stream`): an MCAP file (profile
            `ros2`, schema encoding `ros2msg`, message encoding `cdr`):
            `/joint_trajectory`, one `trajectory_msgs/msg/JointTrajectory`
            at time 0 with every sample as a point (the joints of `amp`:
            positions, velocities, accelerations, `time_from_start`), and
            `/contacts`, one `gaitd_msgs/msg/Contacts` per sample at its
            time (`stamp`, `legs`, `contact`, `force_x`, `force_z`,
            `foot_x`, `foot_z`, `phase`, `stride`). Channel metadata give
            the units, gait, orbit and model.
          - `ocs2` (`application/json`): the OCS2 mode schedule:
            `modeSequence` (contact flags as OCS2's mode numbers: bit 3 LF,
            bit 2 RF, bit 1 LH, bit 0 RH; STANCE 15, FLY 0), `modeNames`
            (`LF_RH`, ...), `switchingTimes` (from 0 to strides * T, one
            more than the modes), `eventTimes` (the inner switching
            times), `legEvents` (each leg's touchdown and liftoff times),
            `legOrder`, `period`, `strides`, `time_unit`; not limited by
            the sample count.
        schema: { type: string, enum: [json, csv, events.csv, npz, amp, mcap, ocs2], default: json }
      - $ref: "#/components/parameters/MassKg"
      - $ref: "#/components/parameters/LegLengthM"
      - $ref: "#/components/parameters/Gravity"
      - name: thigh_m
        in: query
        description: |
          Joint space of a two-link leg: thigh length in m (needs
          `mass_kg` and `leg_length_m`, and `shank_m`). Finite and in
          (0, 10 leg_length_m]; thigh + shank must exceed the rest leg
          length. Adds per leg (appended) `hip_angle, knee_angle,
          dhip_angle, dknee_angle, ddhip_angle, ddknee_angle,
          joint_length, joint_foot_x, joint_foot_y, joint_foot_dx,
          joint_foot_dy`; stance legs are the orbit's, swing legs are
          retracted by the clearance profile (gaitd-core `joints`). A leg
          that cannot reach is a 422 naming the time and the leg.
        schema: { type: number, exclusiveMinimum: 0 }
      - name: shank_m
        in: query
        description: Shank length in m (with `thigh_m`); as `thigh_m`.
        schema: { type: number, exclusiveMinimum: 0 }
      - name: clearance_m
        in: query
        description: |
          Swing-foot clearance h in m, in [0, 0.5 leg_length_m]; default
          5 % of the leg length. The foot stays at or above h ramp(sigma)
          over each swing (h over its middle half).
        schema: { type: number, minimum: 0 }
      - name: thigh
        in: query
        description: Thigh length in model units (l0), instead of `thigh_m`.
        schema: { type: number, exclusiveMinimum: 0 }
      - name: shank
        in: query
        description: Shank length in model units (l0), instead of `shank_m`.
        schema: { type: number, exclusiveMinimum: 0 }
      - name: clearance
        in: query
        description: Swing-foot clearance in model units, instead of `clearance_m`.
        schema: { type: number, minimum: 0 }
      - name: knee
        in: query
        description: |
          Which way the knee points: `backward` (behind the hip-foot line,
          knee angle > 0) or `forward` (knee angle < 0).
        schema: { type: string, enum: [forward, backward], default: backward }
      - name: If-None-Match
        in: header
        required: false
        description: |
          Entity tags the client holds (or `*`); when one is this
          trajectory's (weak comparison, any content coding), 304.
        schema: { type: string }
    get:
      tags: [orbits]
      operationId: getTrajectory
      summary: The orbit sampled in time (clock, torso, legs, feet, ground forces, accelerations, events).
      description: |
        Dimensionless unless `mass_kg` and `leg_length_m` are given; then
        times are in s, lengths in m, speeds in m/s, accelerations in
        m/s^2, angular rates in rad/s, angular accelerations in rad/s^2
        and forces in N (`gravity` defaults to 9.81 m/s^2); dimensionless,
        accelerations are in g and angular accelerations in rad/(l0/g).
        Each column names its unit.

        The columns, in this order (stable: new columns are only ever
        appended), legs in the order BL, FL, BR, FR:
        `t`; `x, y, phi, dx, dy, dphi`; per leg `alpha, dalpha, theta,
        length, foot_x, foot_y, grf_x, grf_y, contact` (`alpha_BL`, ...);
        `phase` (t / T - stride, in [0, 1)), `stride` (floor(t / T), from
        0; the uniform grid's endpoint t = strides T is stride `strides`
        at phase 0); `ddx, ddy, ddphi`; per leg `dtheta, ddalpha, ddtheta,
        dlength, ddlength, foot_dx, foot_dy`. Accelerations are the
        model's equations of motion at the sampled state, not finite
        differences: the torso's from the stance forces, the legs' from
        the fixed-foot (stance) or swing equations; `dtheta = dalpha +
        dphi`, `ddtheta = ddalpha + ddphi`; the leg length rates are 0 in
        flight (the leg keeps its rest length), the foot velocities 0 in
        stance (the foot is fixed) and `hip velocity + l dtheta (cos theta,
        sin theta)` in flight.

        The events table (`events` in JSON, or `format=events.csv`) lists
        each leg's touchdown and liftoff in every sampled stride, in time
        order: the orbit's event times wrapped into the stride, as
        `phase` and as `time = (stride + phase) T` in the unit of `t`. The length unit is `leg_length_m` divided by the
        model's `leg_length` (for a robot: its torso length). The
        `trajectory` link of a robot's orbit has the robot's scaling filled
        in; add `rate_hz`, `strides` and `format` to it.

        An orbit never changes, so neither does its trajectory: the body
        is rendered once and kept in memory (`--trajectory-cache-mb`), it
        has a strong `ETag` computed from the request (known before any
        rendering: `If-None-Match` with it answers 304) and
        `Cache-Control: public, max-age=31536000, immutable`. By
        `Accept-Encoding` the body is sent gzip or br coded
        (`Content-Encoding`), with its own tag (`"...-gzip"`).
      responses:
        "200":
          description: The trajectory.
          headers:
            ETag:
              description: Strong entity tag of this body (with `-gzip` or `-br` before the closing quote when coded).
              required: true
              schema: { type: string }
            Cache-Control:
              description: "`public, max-age=31536000, immutable`."
              required: true
              schema: { type: string }
            Content-Encoding:
              description: "`gzip` or `br` when the client accepts it (`Accept-Encoding`); absent for an uncoded body."
              schema: { type: string, enum: [gzip, br] }
            Vary:
              description: "`accept-encoding`."
              schema: { type: string }
          content:
            application/json:
              schema:
                oneOf:
                  - $ref: "#/components/schemas/Trajectory"
                  - $ref: "#/components/schemas/AmpMotion"
                  - $ref: "#/components/schemas/Ocs2Schedule"
            text/csv:
              schema:
                type: string
                description: "`format=csv`: a header line `name [unit],...`, then one line per sample. `format=events.csv`: a header line `leg,kind,stride,time [unit],phase [1]`, then one line per event."
            application/zip:
              schema:
                type: string
                format: binary
                description: "`format=npz`: a numpy archive (see `format`)."
            application/octet-stream:
              schema:
                type: string
                format: binary
                description: "`format=mcap`: an MCAP file of ROS 2 messages (see `format`)."
        "304":
          description: The client's copy (its `If-None-Match`) is this trajectory; no body.
          headers:
            ETag:
              description: The matching entity tag.
              required: true
              schema: { type: string }
            Cache-Control:
              description: "`public, max-age=31536000, immutable`."
              required: true
              schema: { type: string }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "422": { $ref: "#/components/responses/ComputationFailed" }
        "500": { $ref: "#/components/responses/Internal" }
        "503": { $ref: "#/components/responses/Timeout" }
  /v1/residual:
    post:
      tags: [orbits]
      operationId: residual
      security: [{}, {bearer: []}]
      summary: The 22 residuals of an orbit on a model.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              required: [orbit]
              additionalProperties: false
              properties:
                model: { $ref: "#/components/schemas/ModelParams" }
                orbit: { $ref: "#/components/schemas/OrbitVector" }
      responses:
        "200":
          description: The residuals (13 periodicity, 8 ground, 1 section).
          content:
            application/json:
              schema:
                type: object
                required: [max_abs_residual, residual, layout, admissible, admissibility]
                properties:
                  max_abs_residual: { type: number }
                  admissible:
                    type: boolean
                    description: Whether the orbit is a gait of the model (MODEL.md §2); a residual near zero alone does not say so.
                  violation: { type: [string, "null"], description: "The worst failing condition, in words." }
                  admissibility:
                    type: object
                    required: [checks]
                    properties:
                      checks:
                        type: array
                        items: { $ref: "#/components/schemas/AdmissibilityCheck" }
                  residual:
                    type: array
                    items: { type: [number, "null"] }
                    minItems: 22
                    maxItems: 22
                  layout: { $ref: "#/components/schemas/Layout" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422": { $ref: "#/components/responses/ComputationFailed" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "429": { $ref: "#/components/responses/RateLimited" }
        "500": { $ref: "#/components/responses/Internal" }
components:
  headers:
    PreferenceApplied:
      description: "`wait=N` (RFC 7240) when the request's `Prefer: wait` was honoured; N is the wait applied, at most 10."
      schema: { type: string, pattern: "^wait=[0-9]+$" }
  parameters:
    JobId:
      name: id
      in: path
      required: true
      description: Job id (32 hex digits).
      schema: { type: string }
    ModelId:
      name: model_id
      in: path
      required: true
      description: Model id (16 hex digits, the content address of its parameters).
      schema: { type: string, pattern: "^[0-9a-f]{16}$" }
    OrbitId:
      name: id
      in: path
      required: true
      description: Orbit id.
      schema: { type: integer, format: int64 }
    MassKg:
      name: mass_kg
      in: query
      description: Robot mass in kg, in [1e-5, 1e5]; with leg_length_m, output is in SI units.
      schema: { type: number, minimum: 0.00001, maximum: 100000 }
    LegLengthM:
      name: leg_length_m
      in: query
      description: Resting leg length in m, in [1e-4, 100]; with mass_kg.
      schema: { type: number, minimum: 0.0001, maximum: 100 }
    Gravity:
      name: gravity
      in: query
      description: Gravity in m/s^2, in [0.1, 100]; only with mass_kg and leg_length_m.
      schema: { type: number, minimum: 0.1, maximum: 100, default: 9.81 }
  responses:
    BadRequest:
      description: |
        The request breaks what this document states: it is malformed
        (JSON syntax, types, unknown fields, path or query syntax) or a
        value is outside its stated range; `field` and `allowed` name which
        and what is accepted. A request that is well formed but wrong in
        how its values go together is a 422 instead.
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
          example:
            type: /problems/invalid-input
            title: Invalid input
            status: 400
            detail: "`speed` = 25 is out of range"
            field: speed
            allowed: "finite and in [0, 20]"
    Inconsistent:
      description: |
        Well formed, but a value is wrong given the others
        (`/problems/inconsistent-input`; `field` names the one to change,
        `fields` every one involved): here, `mass_kg` and `leg_length_m`
        are given together or not at all, and `gravity` only with them.
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
          example:
            type: /problems/inconsistent-input
            title: Inconsistent input
            status: 422
            detail: "`mass_kg` is missing"
            field: mass_kg
            fields: [mass_kg]
            allowed: given together with leg_length_m
    NotFound:
      description: No such resource (or no such route).
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    Conflict:
      description: The job has already finished.
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    TooLarge:
      description: The request body exceeds the server's limit (64 KiB by default).
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    UnsupportedMediaType:
      description: The body is not `application/json`.
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    GaitAbsent:
      description: |
        The gait does not exist at this speed on this model (or a
        correction onto it failed); `intervals` lists the apex speed
        intervals where it exists.
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
          example:
            type: /problems/gait-absent
            title: Gait does not exist at this speed
            status: 422
            detail: "gait HG does not exist at apex speed 8 for this model; it exists for speeds [4.6000, 6.2000]"
            field: speed
            intervals: [[4.6, 6.2]]
    UnknownPoint:
      description: |
        The model's atlas has no bifurcation point with this label
        (`/problems/unknown-point`); `labels` lists the labels it has (as
        in `GET /v1/models/{model_id}/bifurcations`). Or a value is wrong
        given the others (`/problems/inconsistent-input`: `from` or `to`
        not a valid value of the parameter, an interval that does not
        contain the model's value, too many points).
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
          example:
            type: /problems/unknown-point
            title: No such bifurcation point
            status: 422
            detail: "the atlas of model 66a3bfa3e8c1cd4e has no bifurcation point labelled `Z`; it has A, B, C, D, E, F, G"
            field: point
            allowed: "one of A, B, C, D, E, F, G"
            labels: [A, B, C, D, E, F, G]
    ComputationFailed:
      description: |
        The orbit could not be evaluated or simulated
        (`/problems/computation-failed`), or a value is wrong given the
        others (`/problems/inconsistent-input`: `mass_kg` without
        `leg_length_m`, more samples than the server returns, an orbit
        whose event times are not within (-T, 2T) of its period).
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    Internal:
      description: A server failure (logged; no details are given).
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    Unauthorized:
      description: "The server has an API token and the request did not carry it (`Authorization: Bearer TOKEN`)."
      headers:
        WWW-Authenticate: { schema: { type: string } }
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    Timeout:
      description: |
        Service unavailable, with `Retry-After`: the request took longer
        than the server's limit (30 s by default; `/problems/timeout`), or
        the job queue is full (`--max-pending-jobs`, default 32;
        `/problems/overloaded`) and the request needed a new job.
      headers:
        Retry-After:
          description: Seconds to wait before retrying.
          schema: { type: integer }
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    RateLimited:
      description: |
        This client (by IP address) has made more POSTs in the last minute
        than the server allows (`--posts-per-minute`, off by default;
        `/problems/rate-limited`), or, for `POST /v1/designs` and `POST
        /v1/maps`, the most design and map jobs (4) are queued or running
        already (`/problems/studies-busy`; they run one at a time and do
        not count in the job queue, so gait requests are still taken),
        or, for `POST /v1/sweeps`, the sweep would take the sweep points
        queued or running past 8192 (`/problems/sweeps-busy`); retry after
        `Retry-After` seconds.
      headers:
        Retry-After:
          description: Seconds to wait before retrying.
          schema: { type: integer }
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: |
        Only when the server was started with an API token
        (`--api-token` / `GAITD_API_TOKEN`): POST requests must
        carry `Authorization: Bearer TOKEN` (401 otherwise); reads are open.
  schemas:
    Problem:
      description: An RFC 9457 problem document.
      type: object
      required: [type, title, status, detail]
      properties:
        type:
          type: string
          description: |
            One of /problems/malformed-body, /problems/malformed-query,
            /problems/invalid-input, /problems/invalid-model-parameter,
            /problems/conflicting-fields,
            /problems/gait-absent, /problems/unknown-point,
            /problems/computation-failed,
            /problems/not-found, /problems/method-not-allowed,
            /problems/conflict, /problems/body-too-large, /problems/timeout,
            /problems/client-error, /problems/internal.
        title: { type: string }
        status: { type: integer }
        detail: { type: string }
        field:
          type: string
          description: |
            The offending field (`speed`, `speed_m_per_s`, `gait`,
            `model.leg_stiffness`, `robot.mass_kg`, `rate_hz`, `point`,
            `parameter`, `from`, `body`, ...).
        fields:
          type: array
          description: |
            For fields that do not go together, or whose values are wrong
            together (an interval that does not contain the model's value),
            every field involved.
          items: { type: string }
        allowed: { type: string, description: What the field accepts. }
        intervals:
          type: array
          description: For an absent gait, the apex speed intervals where it exists (the model's units).
          items:
            type: array
            items: { type: number }
            minItems: 2
            maxItems: 2
        intervals_m_per_s:
          type: array
          description: For an absent gait of a robot, the same intervals in m/s.
          items:
            type: array
            items: { type: number }
            minItems: 2
            maxItems: 2
        advice:
          type: string
          description: |
            For an absent gait whose nearest interval ends at a fold or a
            gait switch: how that end moves with each parameter, in words
            (in m/s per unit of the robot's fields for a robot), e.g. "BG
            starts at 7.2465 m/s here (the slowest orbit of its branch, a
            fold); it starts lower with a smaller com_from_hind_hip_m (about
            +73.338 m/s per m), or ...". `gaitd design` and the library's
            `gaitd_core::design` find the nearest design that has the gait.
        sensitivities:
          type: object
          description: |
            The same as numbers (model units): the model (`params`), the
            `gait`, the `speed` asked, the interval's `end` (located), whether
            it is the `lower` end, its `kind` (`{"kind": "fold"}`,
            `{"kind": "gait_switch", "detail": "BE"}`), and `derivatives`:
            [parameter, d end / d parameter] for each parameter that moves it,
            exact (implicit function theorem on the orbit's equations).
          required: [params, gait, speed, end, lower, kind, derivatives]
          properties:
            params: { $ref: '#/components/schemas/ModelParams' }
            gait: { type: string }
            speed: { type: number }
            end: { type: number }
            lower: { type: boolean }
            kind: { type: object }
            derivatives:
              type: array
              items:
                type: array
                minItems: 2
                maxItems: 2
                items: {}
        labels:
          type: array
          description: For an unknown bifurcation point, the labels of the points the model's atlas has.
          items: { type: string }
        errors:
          type: array
          description: |
            For invalid fields of a request: every problem found, all in one
            answer, each naming the field as the client wrote it
            (`model.k`, `model.K` for an unknown member, `robot.mass_kg`,
            `gait`, `speed`). `field`, `detail` and `allowed` repeat the
            first one's.
          items:
            type: object
            required: [field, detail]
            properties:
              field: { type: string }
              detail: { type: string }
              allowed: { type: string }
        gaits:
          type: array
          description: For a gait name that is not a code, every gait code with its meaning.
          items:
            type: object
            required: [code, meaning]
            properties:
              code: { type: string }
              meaning: { type: string }
    Gait:
      type: string
      description: |
        PF pronking; BG/BE bounding (gathered/extended suspension); HG/HE
        half-bounding with spread hind legs; FG/FE half-bounding with spread
        front legs; GG/GE galloping. Requests accept any letter case.
      enum: [PF, BG, BE, HG, HE, FG, FE, GG, GE]
    ModelParams:
      type: object
      description: |
        Overrides of the reference model (dimensionless: torso mass 1,
        gravity 1, torso length 1). The paper's symbols are accepted as
        aliases; a parameter and its alias are never given together.
      additionalProperties: false
      not:
        anyOf:
          - required: [leg_stiffness, k]
          - required: [swing_stiffness, ks]
          - required: [pitch_inertia, J]
          - required: [leg_length, l]
          - required: [com_from_hind_hip, lb]
          - required: [stiffness_ratio, kr]
      properties:
        leg_stiffness: { type: number, exclusiveMinimum: 0, default: 10, description: "k; alias `k`" }
        k: { type: number, exclusiveMinimum: 0 }
        swing_stiffness: { type: number, minimum: 0, default: 20, description: "ks; alias `ks`" }
        ks: { type: number, minimum: 0 }
        pitch_inertia: { type: number, exclusiveMinimum: 0, default: 2, description: "J; alias `J`" }
        J: { type: number, exclusiveMinimum: 0 }
        leg_length: { type: number, exclusiveMinimum: 0, default: 1, description: "l; alias `l`" }
        l: { type: number, exclusiveMinimum: 0 }
        com_from_hind_hip: { type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5, description: "lb; alias `lb`" }
        lb: { type: number, exclusiveMinimum: 0, exclusiveMaximum: 1 }
        stiffness_ratio: { type: number, exclusiveMinimum: 0, default: 1, description: "kr; alias `kr`" }
        kr: { type: number, exclusiveMinimum: 0 }
    CanonicalModelParams:
      type: object
      required: [leg_stiffness, swing_stiffness, pitch_inertia, leg_length, com_from_hind_hip, stiffness_ratio]
      properties:
        leg_stiffness: { type: number }
        swing_stiffness: { type: number }
        pitch_inertia: { type: number }
        leg_length: { type: number }
        com_from_hind_hip: { type: number }
        stiffness_ratio: { type: number }
    GaitRequest:
      type: object
      description: |
        `model` (or neither: the reference model) with `speed`, or `robot`
        with `speed_m_per_s`.
      required: [gait]
      additionalProperties: false
      oneOf:
        - required: [speed]
          not: { anyOf: [{ required: [robot] }, { required: [speed_m_per_s] }] }
        - required: [robot, speed_m_per_s]
          not: { anyOf: [{ required: [model] }, { required: [speed] }] }
      properties:
        model: { $ref: "#/components/schemas/ModelParams" }
        robot: { $ref: "#/components/schemas/Robot" }
        gait: { $ref: "#/components/schemas/Gait" }
        speed:
          type: number
          minimum: 0
          maximum: 20
          description: |
            Apex forward speed dx (the paper's speed axis) in the model's
            units sqrt(g L), finite, in [0, 20]. Not with `robot`.
        speed_m_per_s:
          type: number
          description: |
            Apex forward speed in m/s; only with `robot`. Converted to the
            model's units by sqrt(g L) (L the robot's torso length, g its
            gravity) and rounded to 12 significant digits, it must be in
            [0, 20]: the error then states the range in m/s for this robot.
    AtlasRequest:
      type: object
      description: |
        The model whose whole atlas is asked for: `model`, `robot`, or
        neither (the reference model); not both.
      additionalProperties: false
      not: { required: [model, robot] }
      properties:
        model: { $ref: "#/components/schemas/ModelParams" }
        robot: { $ref: "#/components/schemas/Robot" }
    Robot:
      type: object
      description: |
        A robot in SI units (`gaitd::robot::Robot`). The model's units are
        its mass m, gravity g and torso length L (default: the leg length):
        k = k_SI L / (m g), J = J_SI / (m L^2), l = leg / L, lb = com / L,
        ks = (2 pi f l sqrt(L/g))^2, kr unchanged; each rounded to 12
        significant digits. Results come back with time in sqrt(L/g) s and
        speed in sqrt(g L) m/s. Every field is checked against its range;
        an error names it (`robot.mass_kg`) with the range (`allowed`).
      required: [mass_kg, leg_length_m, leg_stiffness_n_per_m, pitch_inertia_kg_m2, com_from_hind_hip_m, swing_frequency_hz]
      additionalProperties: false
      properties:
        mass_kg: { type: number, minimum: 0.00001, maximum: 100000, description: "Total mass (feet massless), kg." }
        leg_length_m: { type: number, minimum: 0.0001, maximum: 100, description: "Resting leg length, m." }
        torso_length_m:
          type: [number, "null"]
          minimum: 0.0001
          maximum: 100
          description: Hip-to-shoulder distance, m; default the leg length.
        gravity: { type: [number, "null"], minimum: 0.1, maximum: 100, default: 9.81, description: "m/s^2; null is the default." }
        leg_stiffness_n_per_m: { type: number, minimum: 0.001, maximum: 1000000000, description: "Linear stiffness of one leg (mean of hind and front), N/m." }
        pitch_inertia_kg_m2: { type: number, minimum: 1.0e-15, maximum: 1000000000, description: "Torso pitch inertia about the COM, kg m^2." }
        com_from_hind_hip_m: { type: number, exclusiveMinimum: 0, description: "Hind hip to COM along the torso, m; less than the torso length." }
        swing_frequency_hz: { type: number, minimum: 0, maximum: 1000, description: "Natural frequency of a swinging leg, Hz." }
        stiffness_ratio: { type: [number, "null"], minimum: 0.001, maximum: 1000, default: 1, description: "Hind/front leg stiffness ratio; null is the default." }
    Scaling:
      type: object
      description: The SI size of a robot as trajectories use it (the query parameters of SI links).
      required: [mass_kg, leg_length_m, gravity]
      properties:
        mass_kg: { type: number }
        leg_length_m: { type: number }
        gravity: { type: number }
    SiUnits:
      type: object
      description: |
        The SI value of each model unit: time sqrt(L/g) in s, length L in m,
        speed sqrt(g L) in m/s, angular rate sqrt(g/L) in rad/s, force m g
        in N, where L = leg_length_m / leg_length (the torso length).
      required: [time, length, speed, angular_rate, force]
      properties:
        time: { type: number }
        length: { type: number }
        speed: { type: number }
        angular_rate: { type: number }
        force: { type: number }
    OrbitSi:
      type: object
      description: An orbit's figures in SI units.
      required: [period_s, speed_m_per_s, mean_speed_m_per_s, units, scaling]
      properties:
        period_s: { type: number, description: "period x sqrt(L/g)" }
        speed_m_per_s: { type: number, description: "Apex speed x sqrt(g L)." }
        mean_speed_m_per_s: { type: number, description: "Mean speed x sqrt(g L)." }
        requested_speed_m_per_s: { type: [number, "null"], description: "The speed asked for, in m/s." }
        units: { $ref: "#/components/schemas/SiUnits" }
        scaling: { $ref: "#/components/schemas/Scaling" }
    OrbitVector:
      type: array
      description: |
        The 22 numbers of an orbit in the reference layout: dx, y, dy, phi,
        dphi, alpha/dalpha of BL, FL, BR, FR, the touchdown/liftoff times of
        BL, FL, BR, FR, and the period T.
      items: { type: number }
      minItems: 22
      maxItems: 22
    Layout:
      type: array
      description: The names of the 22 numbers.
      items: { type: string }
      minItems: 22
      maxItems: 22
    Progress:
      type: object
      required: [fraction, current, orbits]
      properties:
        fraction: { type: number, minimum: 0, maximum: 1 }
        current: { type: string, description: What is computed now. }
        orbits: { type: integer, description: Orbits computed so far. }
    Job:
      type: object
      description: |
        A gait job (`kind: gait`: `gait`, `speed`, `result_orbit`), a locus
        job (`kind: locus`: `locus`, `result_locus`), an atlas job
        (`kind: atlas`: no other member of its own; once it succeeded
        `links.result` is the model) or a design job (`kind: design`:
        `design`, `result_design`) or a map job (`kind: map`: `map`,
        `result_map`).
      required: [id, status, kind, model_id, progress, cancel_requested, created_at, updated_at, links]
      properties:
        id: { type: string }
        status: { type: string, enum: [queued, running, succeeded, failed, cancelled] }
        kind: { type: string, enum: [gait, locus, atlas, design, map] }
        model_id: { type: string }
        gait: { $ref: "#/components/schemas/Gait", description: "Gait jobs." }
        speed: { type: number, description: "Gait jobs." }
        locus: { $ref: "#/components/schemas/LocusSpec", description: "Locus jobs: the normalised request." }
        progress: { $ref: "#/components/schemas/Progress" }
        cancel_requested: { type: boolean }
        result_orbit: { type: [integer, "null"], description: "Gait jobs: the solved orbit." }
        result_locus: { type: [integer, "null"], description: "Locus jobs: the cached locus." }
        design: { $ref: "#/components/schemas/DesignSpec", description: "Design jobs: the normalised request." }
        result_design: { type: [integer, "null"], description: "Design jobs: the cached design." }
        map: { type: object, description: "Map jobs: the normalised request." }
        result_map: { type: [integer, "null"], description: "Map jobs: the cached map." }
        error:
          description: Why the job failed.
          oneOf:
            - { $ref: "#/components/schemas/Problem" }
            - { type: "null" }
        created_at: { type: string }
        updated_at: { type: string }
        robot: { $ref: "#/components/schemas/Robot", description: "The robot (answer to a robot's POST only)." }
        parameters_used: { $ref: "#/components/schemas/CanonicalModelParams", description: "The robot's dimensionless model (answer to a robot's POST only)." }
        si:
          type: object
          description: With a robot or a scaling, the job's speed in SI units.
          properties:
            speed_m_per_s: { type: number, description: "speed x sqrt(g L)" }
            requested_speed_m_per_s: { type: number, description: The speed the robot's POST asked for. }
            units: { $ref: "#/components/schemas/SiUnits" }
            scaling: { $ref: "#/components/schemas/Scaling" }
        links:
          type: object
          required: [self, model]
          properties:
            self: { type: string, description: "The job (with the scaling, if any)." }
            model: { type: string }
            result: { type: string, description: "The orbit (with the scaling, if any), the locus, or for an atlas job the model (with the scaling, if any), once the job succeeded." }
    Orbit:
      type: object
      required: [id, model_id, gait, speed, mean_speed, dphi, period, stable, spectral_radius, max_abs_residual, orbit, layout, links]
      properties:
        id: { type: integer }
        model_id: { type: string }
        gait: { $ref: "#/components/schemas/Gait" }
        speed: { type: number, description: Apex forward speed. }
        requested_speed: { type: [number, "null"] }
        mean_speed: { type: number, description: "Mean forward speed x(T)/T." }
        dphi: { type: number, description: Apex pitch rate. }
        period: { type: number }
        stable: { type: boolean, description: "Whether every non-trivial Floquet multiplier of the apex return map lies on or inside the unit circle (to 1e-6); false where they could not be computed." }
        spectral_radius: { type: [number, "null"], description: "Largest modulus of the non-trivial Floquet multipliers (smaller is more stable; null where they could not be computed)." }
        footfalls:
          type: array
          description: "The legs in touchdown order from the apex, e.g. [BL, BR, FL, FR] (transverse gallop) or [BL, BR, FR, FL] (rotary); legs landing together in layout order."
          items: { type: string, enum: [BL, FL, BR, FR] }
          minItems: 4
          maxItems: 4
        suspension:
          type: string
          enum: [gathered, extended]
          description: |
            The suspension read off the apex geometry (feet closer together
            than the hips: gathered). The gait label follows the sign of
            dphi at the apex, as the paper's data does; off centre the two
            readings can differ.
        max_abs_residual: { type: number }
        orbit: { $ref: "#/components/schemas/OrbitVector" }
        layout: { $ref: "#/components/schemas/Layout" }
        branch_id: { type: [integer, "null"] }
        robot: { $ref: "#/components/schemas/Robot", description: "The robot (answer to a robot's POST only)." }
        parameters_used:
          $ref: "#/components/schemas/CanonicalModelParams"
          description: The parameters of the orbit's model (a robot's POST and GET /v1/orbits/{id}).
        si: { $ref: "#/components/schemas/OrbitSi" }
        links:
          type: object
          required: [self, trajectory, model]
          properties:
            self: { type: string, description: "The orbit (with the scaling, if any)." }
            trajectory: { type: string, description: "Its trajectory (with the scaling, if any: then in SI units)." }
            branch: { type: string }
            model: { type: string }
    OrbitDetails:
      allOf:
        - { $ref: "#/components/schemas/Orbit" }
        - type: object
          required: [multipliers, symmetries, timing]
          properties:
            multipliers:
              type: array
              description: Floquet multipliers (re, im) of the apex return map.
              items:
                type: array
                items: { type: number }
                minItems: 2
                maxItems: 2
            symmetries:
              type: object
              properties:
                permutations: { type: array, items: { type: string } }
                time_reversal_residual: { type: number }
                time_reversible: { type: boolean }
            timing:
              type: object
              description: Per-leg phases and duty factors, period, frequency, speeds, stride length, Froude number.
              properties:
                legs:
                  type: array
                  items:
                    type: object
                    properties:
                      leg: { type: string }
                      touchdown_phase: { type: number }
                      liftoff_phase: { type: number }
                      duty_factor: { type: number }
                period: { type: number }
                frequency: { type: number }
                apex_speed: { type: number }
                mean_speed: { type: number }
                stride_length: { type: number }
                froude: { type: number }
                scaled: { type: boolean }
                units: { type: object }
    Model:
      type: object
      required: [id, parameters, created_at, atlas, links]
      properties:
        id: { type: string }
        parameters: { $ref: "#/components/schemas/CanonicalModelParams" }
        created_at: { type: string }
        atlas:
          type: object
          required: [status, branches]
          properties:
            status: { type: string, enum: [none, computing, ready, failed] }
            error: { type: [string, "null"] }
            computed_at: { type: [string, "null"] }
            branches: { type: integer }
            homotopy_from:
              description: >-
                For a model without an in-place hop (COM off centre, or hind and
                front legs making a vertical stance pitch): the fore-aft symmetric
                model (same parameters, lb = 0.5, kr = 1) whose branches were
                carried to this one. Null when the atlas started from the
                model's own in-place hop.
              oneOf:
                - { $ref: "#/components/schemas/CanonicalModelParams" }
                - { type: "null" }
            homotopy_samples:
              description: >-
                Every orbit of the symmetric model carried to this model at fixed
                apex speed and what became of it; null before the atlas exists.
              type: [array, "null"]
              items:
                type: object
                required: [gait, speed, subspace, outcome]
                properties:
                  gait: { type: string }
                  speed: { type: number, description: Apex speed of the sample. }
                  subspace: { type: string }
                  outcome:
                    type: string
                    enum: [arrived, on_branch, vanished, not_followed]
                    description: >-
                      arrived: it reached the model at apex speed `arrival_speed`
                      (its own, unless the orbit of that speed folded away and it
                      drifted along its family) and started the root branches
                      `branches`; on_branch:
                      it landed on `branch`, started by an earlier sample; vanished:
                      its branch folded back or vanished a fraction `reached` of the
                      way, for `reason`; not_followed: the atlas was full.
                  arrival_speed: { type: number }
                  branches: { type: array, items: { type: integer } }
                  branch: { type: integer }
                  reached: { type: number }
                  reason: { type: string }
            gaits:
              description: >-
                Which gait at which speeds: for every gait the atlas has (a key
                per gait, PF to GE), its apex speed intervals [from, to] in the
                model's units, merged and ascending, clipped to the forward
                window (from >= 0) and never of zero width (from < to). Null
                until the atlas is ready.
              oneOf:
                - { $ref: "#/components/schemas/GaitIntervals" }
                - { type: "null" }
            ends:
              description: >-
                What ends each gait's intervals and how it moves
                (`gaitd::sensitivity::interval_ends`): per gait, each end with
                `lower` (the lower end of its interval, else the upper), its
                apex `speed` (a fold's located speed, which can lie just
                outside the sampled interval of `gaits`), its `kind` (`fold`,
                `gait_switch` with the gait it turns into as `detail`,
                `bifurcation_point` with the label, `branch_end` with the
                reason) and `derivatives`: d speed / d parameter in the model's
                units, exact (implicit function theorem on the orbit
                equations, the residual differentiated by dual numbers; at
                a bifurcation point, A-G, by its mixed second derivatives
                on hyper-dual numbers; at an admissibility boundary,
                `branch_end` with `inadmissible`, through the condition's
                margin on dual numbers), per parameter; null where this
                kind of end is not differentiated (a branch that ends for
                another reason: a step below the minimum, the event order,
                a return into a subspace away from any located point) or
                the parameter breaks the branch's symmetry. A branch that
                returns into a smaller subspace at a located point ends
                there (`bifurcation_point`).
                Null until the atlas is ready.
              type: [object, "null"]
              additionalProperties:
                type: array
                items:
                  type: object
                  required: [lower, speed, kind, derivatives]
                  properties:
                    lower: { type: boolean }
                    speed: { type: number }
                    kind:
                      type: object
                      required: [kind]
                      properties:
                        kind: { type: string, enum: [fold, gait_switch, bifurcation_point, branch_end] }
                        detail: {}
                    derivatives:
                      type: object
                      additionalProperties: { type: [number, "null"] }
        si:
          type: object
          description: Only with a scaling.
          required: [gaits_m_per_s, units, scaling]
          properties:
            gaits_m_per_s:
              description: "`atlas.gaits` in m/s; null until the atlas is ready."
              oneOf:
                - { $ref: "#/components/schemas/GaitIntervals" }
                - { type: "null" }
            ends_m_per_s:
              description: >-
                `atlas.ends` for the robot of the scaling and the model: each
                end's `speed_m_per_s`, and `derivatives` in m/s per unit of the
                robot field that sets each parameter (`per` names the unit:
                N/m, kg m^2, m, Hz); the leg length, which sets the unit of
                length, has none.
              type: [object, "null"]
              additionalProperties:
                type: array
                items:
                  type: object
                  properties:
                    lower: { type: boolean }
                    speed_m_per_s: { type: number }
                    derivatives: { type: object, additionalProperties: { type: [number, "null"] } }
                    per: { type: object, additionalProperties: { type: string } }
            units: { $ref: "#/components/schemas/SiUnits" }
            scaling: { $ref: "#/components/schemas/Scaling" }
        links:
          type: object
          properties:
            self: { type: string }
            branches: { type: string }
            bifurcations: { type: string }
            loci: { type: string }
    GaitIntervals:
      type: object
      additionalProperties: false
      patternProperties:
        "^(PF|BG|BE|HG|HE|FG|FE|GG|GE)$":
          type: array
          items:
            type: array
            items: { type: number }
            minItems: 2
            maxItems: 2
    StopReason:
      type: object
      description: Why a branch ended.
      required: [kind]
      properties:
        kind:
          type: string
          enum: [speed_limit, fold_back_to_start, event_order_changed, non_physical, inadmissible, step_below_minimum, joined_parent, max_points, cancelled]
        detail:
          description: |
            A sentence; for `inadmissible` (the branch leaves the set of
            admissible gaits, MODEL.md §2, and its last orbit is the
            boundary point) the condition that fails past it.
          oneOf:
            - { type: string }
            - { $ref: "#/components/schemas/AdmissibilityCheck" }
    Readiness:
      type: object
      required: [ready, database_writable, jobs_accepting, jobs_pending, jobs_limit]
      properties:
        ready: { type: boolean }
        database_writable: { type: boolean }
        database_error: { type: [string, "null"] }
        jobs_accepting: { type: boolean }
        jobs_pending: { type: integer, description: Jobs queued or running. }
        jobs_limit: { type: integer, description: "The queue bound (`--max-pending-jobs`)." }
    AdmissibilityCheck:
      type: object
      required: [condition, leg, time, margin]
      properties:
        condition:
          type: string
          enum: [flight_apex, downward_touchdown, upward_liftoff, compressed_stance, torso_above_ground]
          description: |
            flight_apex: no leg in stance at the section t = 0 (margin: time
            to the nearer stride end over T, negative across t = 0);
            downward_touchdown: minus d/dt (y_h - l cos theta) at each
            touchdown; upward_liftoff: dl/dt at each liftoff;
            compressed_stance: (l - max stance length) / l;
            torso_above_ground: the lowest hip height.
        leg: { type: [string, "null"], enum: [BL, FL, BR, FR, null] }
        time: { type: number, description: Where in the stride the margin is smallest. }
        margin: { type: number, description: "Signed margin; the condition holds while margin >= -tolerance (1e-9 T, 1e-7, 1e-7, 0)." }
    BranchSummary:
      type: object
      required: [id, model_id, index, gait, subspace, speed_min, speed_max, stop_reason, orbit_count, links]
      properties:
        id: { type: integer }
        model_id: { type: string }
        index: { type: integer, description: Index of the branch in its atlas. }
        gait: { $ref: "#/components/schemas/Gait" }
        gaits:
          type: array
          description: Every gait along the branch, in order of appearance (dphi can change sign along a branch).
          items: { $ref: "#/components/schemas/Gait" }
        subspace: { type: string, enum: [vertical, pronking, bounding, front_sync, hind_sync, full] }
        parent: { type: [integer, "null"], description: Branch id of the parent. }
        from_bifurcation_index: { type: [integer, "null"] }
        mirror_of: { type: [integer, "null"], description: "Branch id of the branch this one is the image of, under `permutation`." }
        permutation:
          type: [string, "null"]
          enum: [swap_hind, swap_front, swap_left_right, null]
          description: |
            The leg swap that maps this branch to `mirror_of` (and back):
            swap_hind (BL BR), swap_front (FL FR), swap_left_right (BL BR)(FL FR).
            Each image of a gallop has its own footfall order.
        speed_min: { type: number }
        speed_max: { type: number }
        stop_reason: { $ref: "#/components/schemas/StopReason" }
        orbit_count: { type: integer }
        links:
          type: object
          properties:
            self: { type: string }
            model: { type: string }
    Branch:
      allOf:
        - { $ref: "#/components/schemas/BranchSummary" }
        - type: object
          required: [orbits]
          properties:
            orbits:
              type: array
              items:
                type: object
                required: [id, gait, speed, apex_height, dphi, period, stable]
                properties:
                  id: { type: integer }
                  gait: { $ref: "#/components/schemas/Gait" }
                  speed: { type: number }
                  mean_speed: { type: number }
                  apex_height: { type: number, description: "Torso COM height y at the apex (element 1 of the orbit vector), in model units (l0)." }
                  dphi: { type: number }
                  period: { type: number }
                  stable: { type: boolean }
                  spectral_radius: { type: [number, "null"] }
                  footfalls: { type: array, items: { type: string, enum: [BL, FL, BR, FR] }, minItems: 4, maxItems: 4 }
                  suspension: { type: string, enum: [gathered, extended] }
                  max_abs_residual: { type: number }
                  links:
                    type: object
                    properties:
                      self: { type: string }
    Bifurcation:
      type: object
      required: [id, index, label, speed, into, daughters, orbit]
      properties:
        id: { type: integer }
        index: { type: integer }
        label: { type: string, description: "A letter; the paper's A-G where the point matches its table." }
        speed: { type: number }
        on_branch: { type: [integer, "null"], description: Branch id. }
        into: { type: string, description: Subspace of the daughters. }
        daughters: { type: array, items: { type: integer }, description: Branch ids. }
        orbit: { $ref: "#/components/schemas/OrbitVector" }
    LocusRequest:
      type: object
      required: [point, parameter, from, to]
      additionalProperties: false
      properties:
        point:
          type: string
          pattern: "^[A-Za-z0-9]{1,16}$"
          description: |
            Label of a bifurcation point of the model's atlas (A-G, or a
            label such as D2; see its bifurcations). Letters and digits, at
            most 16; any letter case.
        parameter:
          type: string
          description: The model parameter that varies, by field name or the paper's symbol.
          enum: [leg_stiffness, k, swing_stiffness, ks, pitch_inertia, J, leg_length, l, com_from_hind_hip, lb, stiffness_ratio, kr]
        from:
          type: number
          description: |
            Lower end of the interval: a valid value of the parameter (its
            range in ModelParams), at most the model's value.
        to:
          type: number
          description: Upper end, above `from` and at least the model's value.
        step:
          type: number
          exclusiveMinimum: 0
          description: |
            Spacing of the points in the parameter; (to - from) / step at
            most 400. Default (to - from) / 20.
    LocusSpec:
      type: object
      description: A locus request as it is cached and run (normalised).
      required: [point, parameter, from, to, step]
      properties:
        point: { type: string, description: Upper case. }
        parameter: { type: string, description: The field name (never the symbol). }
        from: { type: number }
        to: { type: number }
        step: { type: number, description: The spacing used (the default made explicit). }
    Locus:
      type: object
      description: |
        One curve of a bifurcation point over the parameter, as the
        library returns it (`gaitd::locus::Locus`; it may gain members).
      required: [label, breaking, parameter, points, ends]
      properties:
        label: { type: string }
        breaking:
          type: object
          description: The symmetry breaking followed (for A, one of its two pitchforks).
          properties:
            from: { type: string, description: The subspace of the family the point is on. }
            into: { type: string, description: The subspace of the daughters. }
        parameter: { type: string, description: The parameter's field name. }
        points:
          type: array
          description: |
            The points in order along the curve, through the model's own
            point; the curve can turn back in the parameter (a fold of the
            locus), so the values need not be monotone.
          items:
            type: object
            required: [value, speed, period, orbit, max_abs_residual]
            properties:
              value: { type: number, description: The parameter's value. }
              speed: { type: number, description: Apex speed of the bifurcation point. }
              period: { type: number }
              orbit: { $ref: "#/components/schemas/OrbitVector" }
              max_abs_residual: { type: [number, "null"] }
        ends:
          type: array
          description: Why the curve stops short of the interval's ends, if it does.
          items: { type: string }
    LocusResult:
      type: object
      required: [id, model_id, request, parameters_used, loci, created_at, links]
      properties:
        id: { type: integer }
        model_id: { type: string }
        request: { $ref: "#/components/schemas/LocusSpec" }
        parameters_used: { $ref: "#/components/schemas/CanonicalModelParams" }
        loci:
          type: array
          items: { $ref: "#/components/schemas/Locus" }
        created_at: { type: string }
        links:
          type: object
          required: [self, model]
          properties:
            self: { type: string }
            model: { type: string }
            bifurcations: { type: string }
            loci: { type: string, description: The model's cached loci. }
    LocusSummary:
      type: object
      required: [id, request, created_at, links]
      properties:
        id: { type: integer }
        request: { $ref: "#/components/schemas/LocusSpec" }
        created_at: { type: string }
        links:
          type: object
          properties:
            self: { type: string }
    DesignRequest:
      type: object
      description: |
        As a GaitRequest: `model` (or neither) with `speed` and
        `min_margin`, or `robot` with `speed_m_per_s` and
        `min_margin_m_per_s`; and `free`.
      required: [gait, free]
      additionalProperties: false
      oneOf:
        - oneOf: [{ required: [speed] }, { required: [speed_interval] }]
          not:
            anyOf:
              - { required: [robot] }
              - { required: [speed_m_per_s] }
              - { required: [speed_interval_m_per_s] }
              - { required: [min_margin_m_per_s] }
        - required: [robot]
          oneOf: [{ required: [speed_m_per_s] }, { required: [speed_interval_m_per_s] }]
          not:
            anyOf:
              - { required: [model] }
              - { required: [speed] }
              - { required: [speed_interval] }
              - { required: [min_margin] }
      properties:
        model: { $ref: "#/components/schemas/ModelParams", description: "Overrides of the reference parameters; not with `robot`." }
        robot: { $ref: "#/components/schemas/Robot", description: "A robot in SI units; not with `model`." }
        gait: { $ref: "#/components/schemas/Gait" }
        speed: { type: number, minimum: 0, maximum: 20, description: "Apex speed in the model's units (with `model`, or neither)." }
        speed_m_per_s: { type: number, description: "Apex speed in m/s (with `robot`)." }
        speed_interval:
          type: array
          minItems: 2
          maxItems: 2
          items: { type: number, minimum: 0, maximum: 20 }
          description: |
            Instead of `speed`: [lo, hi], apex speeds the gait's interval
            must cover (lo <= hi, else a 422). The design is then asked for
            at their middle, at least half their width inside
            (`gaitd::design::covering`).
        speed_interval_m_per_s:
          type: array
          minItems: 2
          maxItems: 2
          items: { type: number }
          description: "Instead of `speed_m_per_s`, with `robot`: the same in m/s."
        free:
          type: object
          minProperties: 1
          maxProperties: 6
          description: |
            The parameters the design may change, each `[min, max]` with
            the given model's value inside: with a robot its SI fields
            (leg_stiffness_n_per_m, pitch_inertia_kg_m2,
            com_from_hind_hip_m, swing_frequency_hz, stiffness_ratio),
            without one model parameters by name or symbol. A name of the
            other kind (a robot field without a robot), bounds with min >
            max, bounds that do not contain the model's value or that make
            the model invalid are a 422.
          propertyNames:
            enum: [leg_stiffness, k, swing_stiffness, ks, pitch_inertia, J, leg_length, l, com_from_hind_hip, lb,
                   stiffness_ratio, kr, leg_stiffness_n_per_m, pitch_inertia_kg_m2, com_from_hind_hip_m,
                   swing_frequency_hz]
          additionalProperties:
            type: array
            minItems: 2
            maxItems: 2
            items: { type: number }
        min_margin: { type: number, minimum: 0, description: "Least distance of the speed from the ends of the gait's interval on the design, in the model's units (not with `robot`); default 0." }
        min_margin_m_per_s: { type: number, minimum: 0, description: "The same in m/s (with `robot`)." }
        objective:
          type: string
          enum: [nearest, stable, smallest_spectral_radius]
          default: nearest
          description: |
            What the design optimises besides the gait existing at the
            speed: `nearest` (the least relative change), `stable` (the
            nearest design found, along each free parameter from the
            nearest design with the gait, whose orbit of the gait at the
            speed is stable: every non-trivial Floquet multiplier on or
            inside the unit circle; the boundary located by bisection), or
            `smallest_spectral_radius` (a compass search from the nearest
            design with the gait: a local minimum of the orbit's spectral
            radius). Each trial is a targeted atlas; the answer is verified
            by a plain solve.
    DesignSpec:
      type: object
      description: A design request as it is cached and run (normalised; the speed and margin in the model's units).
      required: [gait, speed, free, min_margin]
      properties:
        covering: { type: array, items: { type: number }, description: "The speed interval asked to be covered (model units), if one was." }
        gait: { $ref: "#/components/schemas/Gait" }
        speed: { type: number }
        robot: { $ref: "#/components/schemas/Robot" }
        free: { type: object }
        min_margin: { type: number }
        objective: { type: string, enum: [stable, smallest_spectral_radius], description: "Left out for `nearest`." }
    DesignResult:
      type: object
      description: |
        The answer of `gaitd::design::report`, in the request's units
        (m/s with a robot), beside the request. `outcome`:
        `already_there` (the given model has the gait at the speed),
        `found` (a design) or `none` (no design within the bounds). With a
        design: `robot` (with the free fields changed) or `model`,
        `parameters_used` (its dimensionless model), `orbit` (22
        numbers), `stable`, `spectral_radius`, `solution` (the orbit's
        report), `interval` (the gait's speed interval on the design that
        contains the speed), `margin`, `changes`, `relative_change`. With
        none: the best design reached, `reason` (naming the bound that
        stopped the search), `bounds_reached`, `best_end_speed`. With a
        stability `objective`: `objective`, and for a design `start` (the
        nearest design with the gait, where the search started, as
        `robot` or `model`) and `start_spectral_radius`; for none
        `best_spectral_radius` (the smallest of the designs tried).
      required: [id, model_id, request, outcome, created_at, links]
      properties:
        id: { type: integer }
        model_id: { type: string, description: The given model's id. }
        request: { $ref: "#/components/schemas/DesignSpec" }
        outcome: { type: string, enum: [already_there, found, none] }
        robot: { $ref: "#/components/schemas/Robot" }
        model: { type: object }
        parameters_used: { $ref: "#/components/schemas/CanonicalModelParams" }
        orbit: { $ref: "#/components/schemas/OrbitVector" }
        stable: { type: boolean }
        spectral_radius: { type: [number, "null"] }
        solution: { type: object }
        interval: { type: array, items: { type: number }, minItems: 2, maxItems: 2 }
        objective: { type: string, enum: [nearest, stable, smallest_spectral_radius] }
        start: { type: object }
        start_spectral_radius: { type: [number, "null"] }
        best_spectral_radius: { type: [number, "null"] }
        margin: { type: number }
        changes: { type: array, items: { type: object } }
        relative_change: { type: number }
        moved_end: { type: [object, "null"] }
        search: { type: string }
        atlases: { type: integer }
        reason: { type: string }
        bounds_reached: { type: array, items: { type: array } }
        best_end_speed: { type: [number, "null"] }
        created_at: { type: string }
        links:
          type: object
          required: [self, model]
          properties:
            self: { type: string }
            model: { type: string }
    MapRequest:
      type: object
      required: [axes]
      additionalProperties: false
      description: "`model` (or neither) with `max_speed`, or `robot` with `max_speed_m_per_s`; and `axes`."
      not:
        anyOf:
          - { required: [robot, max_speed] }
          - { required: [model, robot] }
          - { required: [max_speed_m_per_s], not: { required: [robot] } }
      properties:
        model: { $ref: "#/components/schemas/ModelParams" }
        robot: { $ref: "#/components/schemas/Robot" }
        axes:
          type: object
          minProperties: 1
          maxProperties: 2
          description: |
            One or two parameters, each `[min, max, samples]` (min < max,
            2 <= samples <= 64, at most 256 models in all): with a robot
            its SI fields (leg_stiffness_n_per_m, pitch_inertia_kg_m2,
            com_from_hind_hip_m, swing_frequency_hz, stiffness_ratio),
            without one model parameters by name or symbol. Values the
            model cannot take, or a name of the other kind, are a 422.
          propertyNames:
            enum: [leg_stiffness, k, swing_stiffness, ks, pitch_inertia, J, leg_length, l, com_from_hind_hip, lb,
                   stiffness_ratio, kr, leg_stiffness_n_per_m, pitch_inertia_kg_m2, com_from_hind_hip_m,
                   swing_frequency_hz]
          additionalProperties:
            type: array
            minItems: 3
            maxItems: 3
            items: { type: number }
        gait: { $ref: "#/components/schemas/Gait" }
        max_speed: { type: number, description: "Top apex speed of each atlas, in the model's units, in (0, 20]; default 10." }
        max_speed_m_per_s: { type: number, description: "The same in m/s (with `robot`)." }
    MapResult:
      type: object
      required: [id, model_id, request, map, created_at, links]
      properties:
        id: { type: integer }
        model_id: { type: string }
        request: { type: object, description: "The normalised request (`gaitd::map::MapRequest`)." }
        map:
          type: object
          description: |
            `gaitd::map::ExistenceMap`: `axes`, `speed_unit`, `max_speed`,
            `gait`, and `points`, one per grid point: `values` (by axis
            name), `params` (its model), `gaits` (each gait's `intervals`,
            each with `lower` and `upper` ends: `speed`, `interval_speed`,
            `kind`, `derivatives` by axis name) and `error`.
        created_at: { type: string }
        links:
          type: object
          required: [self, csv, model]
          properties:
            self: { type: string }
            csv: { type: string }
            model: { type: string }
    SweepRequest:
      type: object
      additionalProperties: false
      description: "`model` (or neither), and exactly one of `grid` and `points`."
      oneOf:
        - { required: [grid], not: { required: [points] } }
        - { required: [points], not: { required: [grid] } }
      properties:
        model: { $ref: "#/components/schemas/ModelParams" }
        grid:
          type: object
          minProperties: 1
          description: |
            Parameters of the model by name or symbol, each `[min, max,
            samples]` (min <= max, samples >= 1, one sample where min =
            max); every combination, the first parameter in name order
            varying slowest; at most 4096 models. Values the model cannot
            take are a 422.
          propertyNames:
            enum: [leg_stiffness, k, swing_stiffness, ks, pitch_inertia, J, leg_length, l, com_from_hind_hip, lb,
                   stiffness_ratio, kr]
          additionalProperties:
            type: array
            minItems: 3
            maxItems: 3
            items: { type: number }
        points:
          type: array
          minItems: 1
          maxItems: 4096
          description: Each point's parameters that replace the base model's (by name or symbol).
          items:
            type: object
            propertyNames:
              enum: [leg_stiffness, k, swing_stiffness, ks, pitch_inertia, J, leg_length, l, com_from_hind_hip, lb,
                     stiffness_ratio, kr]
            additionalProperties: { type: number }
    SweepPoint:
      type: object
      required: [point, model_id, params, status, links]
      properties:
        point: { type: integer, description: "Its position in the sweep (0-based)." }
        model_id: { type: string }
        params: { $ref: "#/components/schemas/CanonicalModelParams" }
        status:
          type: string
          enum: [queued, running, succeeded, failed, cancelled, not_queued]
          description: "`not_queued`: no job computes it (its row is of an older atlas version); post the sweep again."
        job_id: { type: string, description: "The atlas job of this point, if one was queued." }
        gaits:
          type: array
          description: |
            Every gait of its atlas (succeeded points): `gait`, `intervals`
            (apex speed intervals), `stable` (apex speeds where its
            orbits are stable), `least_spectral_radius`.
          items:
            type: object
            required: [gait, intervals, stable]
            properties:
              gait: { $ref: "#/components/schemas/Gait" }
              intervals: { type: array, items: { type: array, items: { type: number }, minItems: 2, maxItems: 2 } }
              stable: { type: array, items: { type: array, items: { type: number }, minItems: 2, maxItems: 2 } }
              least_spectral_radius: { type: [number, "null"] }
        bifurcations:
          type: array
          description: "Each bifurcation point of its atlas: `[label, apex speed]`."
          items: { type: array, minItems: 2, maxItems: 2 }
        error: { type: string, description: "Why its atlas failed (failed points)." }
        links:
          type: object
          required: [model]
          properties:
            model: { type: string }
            job: { type: string }
    Sweep:
      type: object
      required: [id, status, model_id, request, created_at, progress, table, links]
      properties:
        id: { type: string }
        status:
          type: string
          enum: [running, succeeded, incomplete]
          description: "`running` while a point is queued or running; then `succeeded`, or `incomplete` where a point was cancelled or is not queued."
        model_id: { type: string, description: The base model. }
        request: { type: object, description: "The request's `grid` or `points`, as given." }
        created_at: { type: string }
        progress:
          type: object
          required: [fraction, points, queued, running, succeeded, failed, cancelled, not_queued]
          properties:
            fraction: { type: number, minimum: 0, maximum: 1, description: "Finished points whole, running ones by their progress." }
            points: { type: integer }
            queued: { type: integer }
            running: { type: integer }
            succeeded: { type: integer }
            failed: { type: integer }
            cancelled: { type: integer }
            not_queued: { type: integer }
        table:
          type: array
          description: One row per point, in the request's order.
          items: { $ref: "#/components/schemas/SweepPoint" }
        links:
          type: object
          required: [self, csv, cancel, model]
          properties:
            self: { type: string }
            csv: { type: string }
            cancel: { type: string }
            model: { type: string }
    AmpMotion:
      description: "`format=amp`: an AMP motion file (the frame layout is in the `format` parameter)."
      type: object
      required: [LoopMode, FrameDuration, EnableCycleOffsetPosition, EnableCycleOffsetRotation, MotionWeight, Frames, gaitd]
      properties:
        LoopMode: { type: string, enum: [Wrap] }
        FrameDuration: { type: number }
        EnableCycleOffsetPosition: { type: boolean }
        EnableCycleOffsetRotation: { type: boolean }
        MotionWeight: { type: number }
        Frames:
          type: array
          items: { type: array, items: { type: number } }
        gaitd:
          type: object
          description: The names and units of a frame's entries, legs, joints, gait, orbit and model.
    Ocs2Schedule:
      description: "`format=ocs2`: the OCS2 mode schedule (see the `format` parameter)."
      type: object
      required: [modeSequence, modeNames, switchingTimes, eventTimes, legOrder, legEvents, period, strides, time_unit]
      properties:
        modeSequence: { type: array, items: { type: integer, minimum: 0, maximum: 15 } }
        modeNames: { type: array, items: { type: string } }
        switchingTimes: { type: array, items: { type: number } }
        eventTimes: { type: array, items: { type: number } }
        legOrder: { type: array, items: { type: string } }
        modeBits: { type: object }
        legEvents: { type: object }
        period: { type: number }
        strides: { type: integer }
        time_unit: { type: string }
    Trajectory:
      type: object
      required: [columns, rows, rate_hz, sample_interval, strides, grid, loop, wrap_interval, period, stride_displacement, scaled, time_unit, events]
      properties:
        columns:
          type: array
          items:
            type: object
            required: [name, unit]
            properties:
              name: { type: string }
              unit: { type: string }
        rows:
          type: array
          description: One array of numbers per sample, in column order.
          items:
            type: array
            items: { type: number }
        rate_hz: { type: number }
        sample_interval: { type: number, description: "Time between consecutive samples: D / n on the uniform grid, 1 / rate_hz on the exact one." }
        strides: { type: integer }
        grid: { type: string, enum: [uniform, exact] }
        loop: { type: boolean }
        wrap_interval:
          type: [number, "null"]
          description: For a loop, the time from the last sample to the repeat of the first (sample_interval on the uniform grid, T - t_last on the exact one); null otherwise.
        period: { type: number }
        stride_displacement: { type: number }
        scaled: { type: boolean }
        time_unit: { type: string, enum: [s, "sqrt(l0/g)"], description: "The unit of t, of the intervals, of period and of the events' times." }
        events:
          type: array
          description: The touchdowns and liftoffs of the sampled strides, in time order (8 a stride).
          items:
            type: object
            required: [leg, kind, stride, time, phase]
            properties:
              leg: { type: string, enum: [BL, FL, BR, FR] }
              kind: { type: string, enum: [touchdown, liftoff] }
              stride: { type: integer, minimum: 0 }
              time: { type: number, description: "(stride + phase) T, in time_unit." }
              phase: { type: number, minimum: 0, exclusiveMaximum: 1 }
