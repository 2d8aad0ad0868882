openapi: 3.0.3
info:
  title: EdgeVLN serve
  version: "1"
  description: >
    `edgevln serve` (docs/serving.md): StreamVLN's real-robot route /eval_vln and EdgeVLN's
    JSON API /v1 over one shared backbone. Every error is an Error object. With --token,
    every route but /health needs `Authorization: Bearer <token>`.
servers:
  - url: http://127.0.0.1:5801
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
  schemas:
    Error:
      type: object
      required: [error]
      properties:
        error: {type: string, description: names the field and what was expected}
    ActionCode:
      type: integer
      enum: [0, 1, 2, 3]
      description: STOP=0, FORWARD=1, LEFT=2 (turn left 15°), RIGHT=3 (turn right 15°)
    Depth:
      oneOf:
        - type: object
          required: [format, data]
          properties:
            format: {type: string, enum: [png16_mm]}
            data: {type: string, format: byte, description: 16-bit single-channel PNG, millimetres, 0 = no reading}
        - type: object
          required: [format, width, height, data]
          properties:
            format: {type: string, enum: [f32_m]}
            width: {type: integer, minimum: 1}
            height: {type: integer, minimum: 1}
            data: {type: string, format: byte, description: width*height little-endian float32 metres}
    Pose:
      description: camera-to-world; world y-up, camera looks along -z, +x right, +y up
      oneOf:
        - type: object
          required: [camera_to_world]
          properties:
            camera_to_world:
              type: array
              items: {type: number}
              minItems: 16
              maxItems: 16
              description: row-major 4x4, last row [0, 0, 0, 1]
        - type: object
          required: [position, quaternion]
          properties:
            position: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
            quaternion:
              type: array
              items: {type: number}
              minItems: 4
              maxItems: 4
              description: "[x, y, z, w], normalised by the server"
    Intrinsics:
      type: object
      required: [fx, fy, cx, cy]
      description: pinhole, pixels of the depth image
      properties:
        fx: {type: number, exclusiveMinimum: true, minimum: 0}
        fy: {type: number, exclusiveMinimum: true, minimum: 0}
        cx: {type: number}
        cy: {type: number}
    StepRequest:
      type: object
      required: [rgb]
      properties:
        rgb: {type: string, format: byte, description: a JPEG or PNG file}
        depth: {$ref: '#/components/schemas/Depth'}
        pose: {$ref: '#/components/schemas/Pose'}
        intrinsics: {$ref: '#/components/schemas/Intrinsics'}
    StepReply:
      type: object
      required: [session, step, action, generated, chunk, stop_rank, ms]
      properties:
        session: {type: string}
        step: {type: integer, description: index of this step in the episode}
        action: {$ref: '#/components/schemas/ActionCode'}
        generated: {type: boolean, description: this step ran a model call}
        window_start: {type: boolean, description: present when generated}
        chunk:
          type: array
          items: {$ref: '#/components/schemas/ActionCode'}
          description: the call's parsed chunk; [] when generated is false
        text: {type: string, description: the generated text, when generated}
        prefill_tokens: {type: integer}
        decode_steps: {type: integer}
        drafted_tokens: {type: integer}
        accepted_tokens: {type: integer}
        prune:
          type: object
          description: present when window_start
          properties:
            tokens_in: {type: integer}
            tokens_kept: {type: integer}
            frames_in: {type: integer}
            frames_dropped: {type: integer}
        stop_rank:
          type: number
          nullable: true
          description: the stop head's rank in [0, 1] at a model call (serve --stop-head); null without a head or a model call
        stop_head_fired:
          type: boolean
          description: present with stop_rank; the head's trigger fired, so action is 0 (STOP)
        ms:
          type: object
          properties:
            vision: {type: number}
            prefill: {type: number}
            decode: {type: number}
            prune: {type: number}
            tap: {type: number}
            stop_head: {type: number}
            total: {type: number}
  responses:
    BadRequest: {description: bad input, content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}}
    Unauthorized: {description: missing or wrong bearer token, content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}}
    NotFound: {description: unknown session, content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}}
    TooLarge: {description: body over --max-body-bytes or instruction over --max-instruction-bytes, content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}}
    WrongType: {description: wrong Content-Type, or a compressed body (Content-Encoding), content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}}
    LengthRequired: {description: a chunked body (send Content-Length), content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}}
    Busy: {description: backbone busy past --queue-timeout, content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}}
security:
  - bearer: []
paths:
  /eval_vln:
    post:
      summary: StreamVLN's real-robot route (one model call, the whole chunk)
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              type: object
              required: [image, json]
              properties:
                image: {type: string, format: binary, description: "JPEG whose RGB channels hold B, G, R (Go2 client); the server swaps R and B"}
                json: {type: string, description: '{"reset": bool, "instruction"?: string}'}
      responses:
        "200":
          description: the chunk; [0] for every request after a STOP until a reset
          content:
            application/json:
              schema:
                type: object
                required: [action]
                properties:
                  action: {type: array, items: {$ref: '#/components/schemas/ActionCode'}}
        "400": {$ref: '#/components/responses/BadRequest'}
        "401": {$ref: '#/components/responses/Unauthorized'}
        "409": {description: a new instruction without reset, content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}}
        "411": {$ref: '#/components/responses/LengthRequired'}
        "413": {$ref: '#/components/responses/TooLarge'}
        "415": {$ref: '#/components/responses/WrongType'}
        "429": {description: --max-sessions reached, content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}}
        "503": {$ref: '#/components/responses/Busy'}
  /v1/sessions:
    post:
      summary: Create a session (one episode, its own driver)
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              required: [instruction]
              properties:
                instruction: {type: string, minLength: 1}
      responses:
        "201":
          description: created
          content:
            application/json:
              schema:
                type: object
                properties:
                  session: {type: string}
                  instruction: {type: string}
        "400": {$ref: '#/components/responses/BadRequest'}
        "401": {$ref: '#/components/responses/Unauthorized'}
        "411": {$ref: '#/components/responses/LengthRequired'}
        "413": {$ref: '#/components/responses/TooLarge'}
        "415": {$ref: '#/components/responses/WrongType'}
        "429": {description: --max-sessions reached, content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}}
  /v1/sessions/{id}/step:
    post:
      summary: One observation in, one step out
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/StepRequest'}
      responses:
        "200":
          description: the step
          content:
            application/json:
              schema: {$ref: '#/components/schemas/StepReply'}
        "400": {$ref: '#/components/responses/BadRequest'}
        "401": {$ref: '#/components/responses/Unauthorized'}
        "404": {$ref: '#/components/responses/NotFound'}
        "411": {$ref: '#/components/responses/LengthRequired'}
        "413": {$ref: '#/components/responses/TooLarge'}
        "415": {$ref: '#/components/responses/WrongType'}
        "503": {$ref: '#/components/responses/Busy'}
  /v1/sessions/{id}:
    delete:
      summary: Close a session
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
      responses:
        "200":
          description: deleted
          content:
            application/json:
              schema: {type: object, properties: {deleted: {type: string}}}
        "401": {$ref: '#/components/responses/Unauthorized'}
        "404": {$ref: '#/components/responses/NotFound'}
  /health:
    get:
      summary: Liveness (no token needed)
      security: []
      responses:
        "200":
          description: serving
          content:
            application/json:
              schema:
                type: object
                properties:
                  status: {type: string, enum: [ok]}
                  sessions: {type: integer}
                  max_sessions: {type: integer}
  /metrics:
    get:
      summary: Prometheus text format 0.0.4 (docs/serving.md lists the metrics)
      responses:
        "200":
          description: metrics
          content:
            text/plain: {schema: {type: string}}
        "401": {$ref: '#/components/responses/Unauthorized'}
