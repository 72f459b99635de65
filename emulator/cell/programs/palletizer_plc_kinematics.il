; palletizer_plc_kinematics.il: palletizer.il plus the paper's PLC-side kinematics.
; GENERATED from palletizer.il and plc_kinematics_part.il by `python -m emulator.cell.program_compose`;
; edit those two files, not this one.
;
; The paper's architecture (sections 1.2, 2, 3.2): the HMI writes the taught points, the pallet
; pattern and the box number (protocols/contract_plc_kinematics.py: D600-D631, command M18);
; the PLC computes eq. 1, the pulse targets (eqs. 2-9) and the linked frequencies (eqs. 17-18)
; in FX3U single-precision float (DEADD ... DATAN), writes them where palletizer.il's linked move
; reads them (D100-D106, D200-D206) and starts that move. Everything else is palletizer.il.
;
; palletizer.il: the palletizing cell's PLC program, FX3U instruction list.
;
; Implements the register contract of docs/register-map.md (declared in protocols/contract.py).
; Axis wiring, as the paper's Fig. 6 (docs/cell.md): x -> Y000 pulses / Y010 sign,
; z -> Y001 / Y011, y -> Y002 / Y012, w -> FX2N-1PG unit 0 (FP pulses, RP direction).
; The paper's own instruction forms: DPLSY D0 D10 Y000 (run to the x rear limit first),
; DSZR X000 X001 Y000 M200 (zero return with DOG search), DDRVA D100 D200 Y000 M100 (absolute
; move; the instruction sets M100 and the program copies it to the sign output: here the
; program sets M100 itself a scan before the start, so the sign is out first), and the 1PG set
; to pulse + direction through BFM#3 b8 = 1.
;
; Inputs:  X000 x DOG   X001 x zero (x drive OP)   X002 z DOG   X003 z zero   X004 y DOG
;          X005 y zero  X006 x front limit  X007 x rear limit  X010 y + limit  X011 y - limit
;          X012 z + limit  X013 z - limit  X014 emergency stop (NC: ON = released)
;          X015-X017, X020 INP of x, y, z, w   X021-X024 ALM of x, y, z, w (ON = no alarm)
;          X025 RD of all four drives (in series)   X026 gripper closed sensor
;          X027 w DOG (also wired to the 1PG's DOG input; a half-travel cam: ON on the - side)
; Outputs: Y000-Y002 pulses  Y010-Y012 signs  Y013 servo on (SON)  Y014 drive reset (RES)
;          Y004-Y006 clear signals (CR) of x, z, y   Y015 gripper solenoid  Y016 alarm lamp
; Internal: M17 move accepted, M19 blocking alarm, M50 reset running, M52 an alarm that stops
;          motion, M53 stop this scan, M54-M56 move checks, M57 an output still pulses,
;          M58 homing waits for RD and free outputs,
;          M300-M305 homing phases, M306-M307 w zero return sent / taken, M310-M313 axes
;          homed, M320-M323 axes arrived, M324 w start sent, M30-M45 alarm bits (-> D30),
;          M60-M75 1PG command bits (-> BFM#25), M400-M415 1PG status (FROM at the top of
;          the scan: it answers the TO of the scan before)

; ---------- first scan: speeds of the three built-in outputs and the 1PG ----------
LD M8002
DMOV K50000 D0          ; DPLSY frequency for the run to the x rear limit (Hz)
DMOV K0 D10             ; DPLSY pulse count 0 = output until stopped (paper 3.1)
DMOV K100000 D8343      ; Y000 maximum speed (Hz)
MOV K1000 D8345         ; Y000 creep speed (Hz)
DMOV K50000 D8346       ; Y000 zero-return speed (Hz)
MOV K100 D8348          ; Y000 acceleration time (ms)
MOV K100 D8349          ; Y000 deceleration time (ms)
DMOV K100000 D8353      ; Y001 (z) likewise
MOV K1000 D8355
DMOV K50000 D8356
MOV K100 D8358
MOV K100 D8359
DMOV K100000 D8363      ; Y002 (y) likewise
MOV K1000 D8365
DMOV K50000 D8366
MOV K100 D8368
MOV K100 D8369
TO K0 K3 H0100 K1       ; 1PG BFM#3: b8 = 1, pulse + direction (paper 3)
DTO K0 K4 K100000 K1    ; 1PG maximum speed (Hz)
DTO K0 K7 K50000 K1     ; 1PG JOG speed (Hz): the wrist jogs off its half-travel DOG
DTO K0 K9 K50000 K1     ; 1PG zero-return speed, high (Hz)
TO K0 K11 K1000 K1      ; 1PG creep speed (Hz)
TO K0 K12 K1 K1         ; 1PG zero-point signals counted for zero return
TO K0 K15 K100 K1       ; 1PG acceleration/deceleration time (ms)

; ---------- guard (issue 13): the program's own state and its working registers ----------
; The program keeps its own state in M460-M499 and D150-D199 (docs/register-map.md: a client
; that writes them causes a fault; cmd_reset then cmd_home recovers). The status bits M20-M23
; and M27 the HMI reads are copies: restored here from M460-M463, M467 (saved at the end of
; every scan), so a client that writes them (forces st_homed, M20) changes nothing.
LD M460
OUT M20                 ; st_homed, st_homing, st_moving, st_move_done, st_estop as the
                        ; last scan left them (M24-M26 follow their inputs below)
LD M461
OUT M21
LD M462
OUT M22
LD M463
OUT M23
LD M467
OUT M27
LD M11
DMOV D8340 D110         ; the current values the move checks compare with, fresh: D110-D117
DMOV D8360 D112         ; are the HMI's copies, a client may have written them
DMOV D8350 D114
DFROM K0 K26 D116 K1
LD M17                  ; a move accepted last scan starts now: on the targets and
DMOV D180 D100          ; frequencies its checks saw (kept in D180-D197 when it was accepted;
DMOV D182 D102          ; a write in between is undone)
DMOV D184 D104
DMOV D186 D106
DMOV D190 D200
DMOV D192 D202
DMOV D194 D204
DMOV D196 D206
LD M8000
ZRST M62 M63            ; 1PG command bits the program never sends (BFM#25 b2, b3, b5, b7,
RST M65                 ; b8, b10-b15): a client that wrote them would hold the 1PG
ZRST M67 M68
ZRST M70 M75

; ---------- controller lease (issue 13): commands from one controller at a time ----------
; The HMI writes D52 (its id) and D53 (1 take or renew = the heartbeat, 2 take over, 3 release)
; in one request; the program answers in the next scan and clears both. It keeps the owner in
; D150 (published in D50) and the time since the owner's last heartbeat in T12 (D51, 0.1 s);
; after 3 s without one the lease is free again (contract.LEASE_TIMEOUT_S). While a lease is
; held, a command bit set by anyone but the owner (whose id is in D54, written just before the
; bit) is cleared and refused with bit 15 (M45); cmd_stop and cmd_estop are always taken.
LD= D150 K0             ; free, or already ours: take or renew
OR= D150 D52
AND= D53 K1
LD= D53 K2              ; take over, whoever holds it
ORB
AND<> D52 K0
OUT M480                ; granted this scan (the heartbeat)
LD M480
MOV D52 D150
LD= D53 K3              ; release, by the owner only
AND= D52 D150
MOV K0 D150
LD<> D52 K0
OR<> D53 K0
FMOV K0 D52 K2          ; the request is answered
LD<> D150 K0
ANI M480
OUT T12 K30             ; the heartbeat timer (3 s, contract.LEASE_TIMEOUT_S)
LD T12
MOV K0 D150             ; expired: the lease is free
LD M8000
MOV D150 D50            ; lease_owner
MOV T12 D51             ; lease_age, 0.1 s
LD<> D150 K0
AND<> D54 D150
OUT M481                ; a command bit now comes from a non-owner
LD M481
AND M10
RST M10
SET M45
LD M481
AND M11
RST M11
SET M45
LD M481
AND M12
RST M12
SET M45
LD M481
AND M13
RST M13
SET M45
LD M481
AND M14
RST M14
SET M45
LD M10
OR M11
OR M12
OR M13
OR M14
MOV K0 D54              ; taken: the next command names its sender again
LD M500
OUT M29                 ; job_active (M500, latched: the HMI sets it at job start and clears
                        ; it when the job ends), inside the status bits

; ---------- guard (issue 13): constants and current values ----------
; A homing runs on constants a client may have written (D0 = 0 made the run to the rear limit
; wait for ever): when cmd_home comes they are written again, the first-scan values (keep
; both equal), and the positioning flags the program leaves OFF go back OFF.
LD M10
DMOV K50000 D0
DMOV K0 D10
MOV K0 D8342            ; bias speeds (power-on 0)
MOV K0 D8352
MOV K0 D8362
MOV K1000 D8345
DMOV K50000 D8346
MOV K100 D8348
MOV K100 D8349
MOV K1000 D8355
DMOV K50000 D8356
MOV K100 D8358
MOV K100 D8359
MOV K1000 D8365
DMOV K50000 D8366
MOV K100 D8368
MOV K100 D8369
RST M8342               ; zero-return direction, DOG and zero-signal logic: not reversed
RST M8345
RST M8346
RST M8352
RST M8355
RST M8356
RST M8362
RST M8365
RST M8366
; A current value that changed while its output was idle was written from outside (FC06/FC10
; on D8340/D8350/D8360: 400000 sent the next move into the front limit): the reference is
; lost, alarm bit 14 (M44), home again. M470-M472: the outputs in use at the end of the last
; scan, D160-D165 their current values then.
LDI M470
ANDD<> D8340 D160
LDI M471
ANDD<> D8350 D162
ORB
LDI M472
ANDD<> D8360 D164
ORB
ANI M8002
SET M44

; ---------- inputs to flags ----------
LD M8000
OUT M8341               ; DSZR clear signal on Y004 (x), Y005 (z), Y006 (y): clears the droop
OUT M8351
OUT M8361
LD X007
OUT M8343               ; Y000 forward limit: x rear limit switch
LD X006
OUT M8344               ; Y000 reverse limit: x front limit switch
LD X012
OUT M8353               ; Y001 forward limit: z + limit
LD X013
OUT M8354               ; Y001 reverse limit: z - limit
LD X010
OUT M8363               ; Y002 forward limit: y + limit
LD X011
OUT M8364               ; Y002 reverse limit: y - limit
LD X015
AND X016
AND X017
AND X020
OUT M24                 ; all drives in position
LD X025
OUT M28                 ; all drives ready
LD X026
OUT M25                 ; gripper closed
LD M8000
FROM K0 K28 K4M400 K1   ; 1PG status: M400 READY, M402 zero return done, M404 error, M405 done
LD M8340
OR M8350
OR M8360
ORI M400
OUT M57                 ; an output still pulses (a stop decelerates after the contacts drop)

; ---------- reset (before the alarms: a cause still present sets its bit again in the same
; scan, so D30 never reads 0 while it is) ----------
LD M14
SET M50                 ; reset in progress
RST M14
LD M50
OUT Y014                ; RES to the drives
OUT M60                 ; 1PG error reset (BFM#25 b0)
OUT T0 K2               ; 200 ms
LD T0
RST M50
ZRST M30 M45            ; a cause still present sets its bit again just below
LD T0
AND X014
RST M27

; ---------- alarms ----------
LDI X021
SET M30                 ; x drive alarm
LDI X022
SET M31                 ; y drive alarm
LDI X023
SET M32                 ; z drive alarm
LDI X024
SET M33                 ; w drive alarm
LD X006
OR X007
OR X010
OR X011
OR X012
OR X013
ANI M21
SET M34                 ; a limit switch outside homing
LDI X014
OR M15
SET M27                 ; emergency stop
SET M36
RST M15
LD M404
SET M38                 ; 1PG error
LD M8000
MOV K4M30 D30           ; alarm code
LD<> D30 K0
OUT M26                 ; any alarm
OUT Y016                ; alarm lamp
LD M30
OR M31
OR M32
OR M33
OR M27
OUT M19                 ; blocking alarm: a drive alarm or the emergency stop
LD M19
OR M34
OR M37
OR M38
OUT M52                 ; an alarm that stops motion (contract.STOPS_MOTION); the refusal
                        ; bits 5, 9, 10 and 11 are information and stop nothing
LD M19
OR M34
RST M20                 ; the servos dropped their droop (a drive alarm, the emergency stop, a
                        ; stroke end): the reference is lost, home again
LD M42                  ; guard (issue 13): the watchdogs (bits 12, 13) and a written current
OR M43                  ; value (bit 14) stop motion as the faults above do (M52 is OUT
OR M44                  ; above: SET adds them for the rest of this scan)
SET M52
LD M42                  ; a homing that stalled or a written current value: not homed
OR M44
RST M20
LD M27
OUT M8349               ; emergency stop: immediate pulse stop on Y000-Y002
OUT M8359
OUT M8369
LD X014
ANI M27
OUT Y013                ; servo on unless emergency stop

; ---------- stop and alarm end any motion (decelerating: the drive contacts drop) ----------
LD M52
OR M16
OUT M53                 ; stop this scan (the 1PG gets STOP below)
RST M21
RST M22
RST M58
ZRST M300 M313
RST M16

; ---------- homing ----------
LD M10
LD M22
OR M17
OR M57
ANB
SET M39                 ; home refused: a move is running or an output still stops (bit 9)
LD M10
ANI M21
ANI M22
ANI M17
ANI M57
ANI M19                 ; a limit switch or a refused move does not block homing
SET M21
RST M20
RST M23                 ; the last move's target no longer holds
RST M34                 ; homing clears the non-blocking alarm bits
RST M35
RST M37
RST M39
RST M40
RST M41
DMOV K100000 D8343      ; full maximum speed again for the zero returns
DMOV K100000 D8353
DMOV K100000 D8363
DTO K0 K4 K100000 K1
SET M58                 ; the phases start once every drive reports RD (pulses before are lost)
LD M10
RST M10
LD M58
AND M28                 ; st_servo_ready: RD of all four drives
ANI M8348               ; and Y000-Y002 free: a move's finished DDRVA holds its output until
ANI M8358               ; its rung runs with the contact OFF, later in the scan than these
ANI M8368               ; (docs/hardware.md#positioning-instructions, output occupancy)
SET M300                ; x: run to the rear limit first (paper 3.1)
SET M302                ; y: zero return
SET M303                ; z: zero return
SET M304                ; w: 1PG zero return
RST M58

LD M305
ANI M8340
RST M305
SET M301                ; Y000 is free again: start the zero return
LD M300
ANI X007
AND Y010                ; the sign went out forward at the last END: pulses start mid-scan
DPLSY D0 D10 Y000       ; run toward the x rear limit until it trips
LD M300
AND X007
RST M300
SET M305                ; wait for Y000 to stop before DSZR takes it

LD M301
DSZR X000 X001 Y000 M200
LD M301
AND M8029
SET M310                ; x homed
RST M301
LD M8329
SET M37

LD M302
DSZR X004 X005 Y002 M201
LD M302
AND M8029
SET M311                ; y homed
RST M302
LD M8329
SET M37

LD M303
DSZR X002 X003 Y001 M202
LD M303
AND M8029
SET M312                ; z homed
RST M303
LD M8329
SET M37

LD M306                 ; the zero return went out in an earlier scan and the 1PG took it:
ANI M402                ; its "zero return done" bit (stale from the last homing) is OFF
SET M307
LD M304
AND M307
AND M400
AND M402
SET M313                ; w homed: this homing's own zero return is done
RST M304
LD M304
AND X027
ANI M61                 ; (M61: the STOP bit sent last scan; a start beside STOP is lost)
OUT M64                 ; 1PG BFM#25 b4: JOG+ off the half-travel DOG first
LD M304
ANI X027
AND M400
ANI M61
ANI M306
OUT M66                 ; 1PG BFM#25 b6: zero return (its rising edge starts it), once
LD M66
SET M306                ; zero return sent

LD M21
AND M310
AND M311
AND M312
AND M313
RST M21
SET M20
ZRST M306 M313

; ---------- the lease covers this program's commands too (palletizer.il's lease block) ----------
LD M481                 ; a command bit from a non-owner while a lease is held: refused (bit 15)
AND M18
RST M18
SET M45
LD M481
AND M610
RST M610
SET M45
LD M18
OR M610
MOV K0 D54              ; taken: the next command names its sender again

; ---------- box cycle: the PLC runs box D630's point-set path (hmi.path.SEGMENTS) ----------
; cmd_place_box M610 starts it: ten segments P->P1->P2 (grip) ->P1->P->Q2->Q1->Q (release)
; ->Q1->Q2->P, each a cmd_move_point of the block below. D632 segment (1-10), D633 result
; (1 running, 2 done, 3 stopped: a stop, a fault or a refused move, D30 says which; 4 the
; gripper did not answer within 5 s), D634 the cycle's box (D630 as it was at the start),
; D635 cycles started (a client waits for it to change). Internal: M611 running, M612 start
; the segment, M613 its move sent, M614/M615 waiting for grip/release, M616 its move done,
; M617 next segment, M618 its move accepted, M619 abort.
LD M610
AND M611
SET M39                 ; refused: a cycle is running (bit 9)
LD M610
ANI M611
MOV D630 D634           ; the cycle's box: a later write to D630 does not change it
INC D635
MOV K1 D633             ; running
MOV K1 D632             ; segment 1
SET M611
SET M612
LD M610
RST M610
LD M612
MOV D634 D630           ; the cycle's box for cmd_move_point's subroutine
MOV K0 D631             ; segments 4 and 10 end at P
LD M612
LD= D632 K1
OR= D632 K3
ANB
MOV K1 D631             ; 1 and 3: P1
LD M612
AND= D632 K2
MOV K2 D631             ; 2: P2
LD M612
LD= D632 K5
OR= D632 K9
ANB
MOV K3 D631             ; 5 and 9: Q2
LD M612
LD= D632 K6
OR= D632 K8
ANB
MOV K4 D631             ; 6 and 8: Q1
LD M612
AND= D632 K7
MOV K5 D631             ; 7: Q
LD M612
SET M18                 ; the segment's move (the block below computes it this scan)
SET M613
RST M618
RST M612
LD M613
LD M17
OR M22
ANB
SET M618                ; accepted (M17 this scan, M22 from the next)
LD M613
AND M618
ANI M17
ANI M22
AND M23
SET M616                ; the move is done: every drive in position
RST M613
LD M616
AND= D632 K2
SET M12                 ; grip at P2
SET M614
LD M616
AND= D632 K7
SET M13                 ; release at Q (the gripper block counts the box in D500)
SET M615
LD M616
ANI M614
ANI M615
SET M617
LD M616
RST M616
LD M614
AND M25
RST M614
SET M617                ; gripped (sensor)
LD M615
ANI M25
ANI M13
RST M615
SET M617                ; released (sensor)
LD M614
OR M615
OUT T20 K50             ; 5 s for the gripper (100 ms timer)
LD M617
INC D632
SET M612
RST M617
LD M612
AND> D632 K10
MOV K2 D633             ; all ten segments done
RST M611
RST M612
LD M611
AND M53
SET M619                ; a stop command or an alarm that stops motion
LD M611
AND M613
ANI M618
ANI M18
ANI M11
ANI M17
ANI M22
SET M619                ; the segment's move was taken but not accepted: refused
LD M619
MOV K3 D633
LD M611
AND T20
MOV K4 D633             ; the gripper did not answer
SET M619
LD M619
RST M611
ZRST M612 M619

; ---------- PLC-side kinematics (palletizer_plc_kinematics.il): point -> targets + frequencies ----------
LD M18
ANI M17
ANI M22
RST M41                 ; a new point clears the last one's refusal
CALL P20                ; D630 box, D631 point -> D100-D106 targets, D200-D206 frequencies
LD M8067
SET M41                 ; operation error (e.g. a point outside DASIN's domain): out of range (bit 11)
RST M8067
RST M8004
LD M18
ANI M17
ANI M22
ANI M41
SET M11                 ; then the linked move of the register contract, as if the HMI had
LD M18                  ; written the targets and frequencies itself
RST M18

; ---------- linked absolute move ----------
LD M17
ANDD<> D200 K0
DMOV D200 D8343         ; max speed := commanded speed, so every axis ramps in the same
LD M17                  ; accel time (slope = max / D8348) and all arrive together: the
ANDD<> D202 K0          ; linkage of eqs. 17-18 then holds with the ramps too
DMOV D202 D8363         ; y (Y002)
LD M17
ANDD<> D204 K0
DMOV D204 D8353         ; z (Y001)
LD M17
ANDD<> D206 K0
DTO K0 K4 D206 K1       ; w: 1PG maximum speed
LD M17
RST M17
SET M22                 ; the drive contacts below were OFF for the whole last scan
LD M11
ANI M20
SET M35                 ; move refused: not homed
LD M11
LD M21
OR M22
OR M17
OR M57
ANB
SET M39                 ; move refused: homing or another move is running (bit 9)
LD M11
AND M20
ANI M21
ANI M22
ANI M17
ANI M57
OUT M56                 ; a move the cell could run now: check its values
LD M56                  ; the checks, one chain each: in other scans each stops at M56
RST M54
RST M55
LD M56
ANDD= D200 K0
ANDD<> D100 D110
SET M54                 ; frequency 0 (the axis stays) but not at its target
LD M56
ANDD= D202 K0
ANDD<> D102 D112
SET M54
LD M56
ANDD= D204 K0
ANDD<> D104 D114
SET M54
LD M56
ANDD= D206 K0
ANDD<> D106 D116
SET M54
LD M56
ANDD> D100 K999999
SET M55                 ; targets +-999,999 pulses, frequencies 10-100,000 Hz or 0:
LD M56
ANDD< D100 K-999999
SET M55                 ; the DDRVA and 1PG ranges, so a move is never half started
LD M56
ANDD> D102 K999999
SET M55
LD M56
ANDD< D102 K-999999
SET M55
LD M56
ANDD> D104 K999999
SET M55
LD M56
ANDD< D104 K-999999
SET M55
LD M56
ANDD> D106 K999999
SET M55
LD M56
ANDD< D106 K-999999
SET M55
LD M56
ANDD> D200 K100000
SET M55
LD M56
ANDD< D200 K10
ANDD<> D200 K0
SET M55
LD M56
ANDD> D202 K100000
SET M55
LD M56
ANDD< D202 K10
ANDD<> D202 K0
SET M55
LD M56
ANDD> D204 K100000
SET M55
LD M56
ANDD< D204 K10
ANDD<> D204 K0
SET M55
LD M56
ANDD> D206 K100000
SET M55
LD M56
ANDD< D206 K10
ANDD<> D206 K0
SET M55
LD M56                  ; (M54/M55 are only fresh in a scan with M56)
AND M54
SET M40                 ; move refused: an axis with frequency 0 is not at its target (bit 10)
LD M56
AND M55
SET M41                 ; move refused: a value out of range (bit 11)
LD M56
ANI M52
ANI M54
ANI M55
SET M17                 ; accepted: start on the next scan, so each DDRVA sees a new edge
RST M35                 ; an accepted move clears the refusal bits
RST M39
RST M40
RST M41
ZRST M320 M324
LD M11
RST M23                 ; taken, accepted or not: st_move_done now speaks of this command
RST M11
LD M17                  ; the move's directions, one scan before its DDRVAs start (each sets
ANDD> D100 D8340        ; the same flag itself: forward = target above the current value), so
SET M100                ; the sign rungs below settle every sign output a scan early
LD M17
ANDD<= D100 D8340
RST M100
LD M17
ANDD> D102 D8360
SET M101                ; y (Y002)
LD M17
ANDD<= D102 D8360
RST M101
LD M17
ANDD> D104 D8350
SET M102                ; z (Y001)
LD M17
ANDD<= D104 D8350
RST M102

LD M22
ANDD<> D200 K0
DDRVA D100 D200 Y000 M100
LD M22
ANDD<> D200 K0
AND M8029
SET M320                ; x arrived
LD M8329
SET M37
LD M22
ANDD= D200 K0
SET M320                ; an axis that does not move has arrived

LD M22
ANDD<> D202 K0
DDRVA D102 D202 Y002 M101
LD M22
ANDD<> D202 K0
AND M8029
SET M321                ; y arrived
LD M8329
SET M37
LD M22
ANDD= D202 K0
SET M321

LD M22
ANDD<> D204 K0
DDRVA D104 D204 Y001 M102
LD M22
ANDD<> D204 K0
AND M8029
SET M322                ; z arrived
LD M8329
SET M37
LD M22
ANDD= D204 K0
SET M322

LDP M22
ANDD<> D206 K0
DTO K0 K17 D106 K1      ; 1PG target address I
DTO K0 K19 D206 K1      ; 1PG operation speed I
LD M22
ANDD<> D206 K0
ANI M323
ANI M61
OUT M69                 ; 1PG BFM#25 b9: single-speed positioning start (absolute, b8 = 0)
LD M22
ANDD<> D206 K0
AND M324                ; the start went out in an earlier scan, so this status answers it
AND M400                ; (BFM#28 b5 "positioning done" is stale from the last move until
AND M405                ; the 1PG takes the start)
SET M323                ; w arrived
LD M69
SET M324                ; w start sent
LD M22
ANDD= D206 K0
SET M323

LD M22
AND M320
AND M321
AND M322
AND M323
AND M24
RST M22
SET M23                 ; move done: every output finished and every drive in position
RST M324

; ---------- gripper ----------
LD M12
SET Y015
RST M12
LD M13
AND M25
INC D500                ; a box was held: count it (D500 is latched)
LD M13
RST Y015
RST M13

; ---------- sign outputs and the 1PG command word ----------
; A sign output is settled at least one scan before its pulses start (they start when the
; instruction executes, mid-scan; Y refreshes at END), and it holds while its output still
; pulses with no drive contact ON (a stop decelerates with the contacts dropped): the drive
; takes the sign with every pulse (docs/hardware.md#positioning-instructions).
LD M300                 ; DPLSY runs forward (toward the rear limit)
LD M301
AND M200
ORB
LD M17                  ; M17: the move starts next scan, M100-M102 already set for it
OR M22
AND M100
ORB
LD M8340                ; Y000 still decelerating with its contacts OFF: hold
ANI M300
ANI M301
ANI M22
AND Y010
ORB
OUT Y010                ; x sign
LD M303
AND M202
LD M17
OR M22
AND M102
ORB
LD M8350                ; Y001
ANI M303
ANI M22
AND Y011
ORB
OUT Y011                ; z sign
LD M302
AND M201
LD M17
OR M22
AND M101
ORB
LD M8360                ; Y002
ANI M302
ANI M22
AND Y012
ORB
OUT Y012                ; y sign
LD M53
OR M27
OUT M61                 ; 1PG BFM#25 b1: STOP, on a stop command or an alarm that stops motion
LD M8000
MOV K4M60 D60
TO K0 K25 D60 K1        ; 1PG operation command

; ---------- guard (issue 13): watchdogs on homing and moves ----------
; Progress: a current value (D8340, D8350, D8360 and the 1PG's D116, as the last scan read
; it) differs from the last scan's (D170-D177). Homing or a move without progress for 2 s sets bit 12 (M42) or bit 13
; (M43), which stops motion. The bound: the slowest motion is a move at 10 Hz (a pulse every
; 0.1 s, the first 0.14 s after the start on the 100 ms ramp); homing creeps at 1 kHz; a phase
; change stands still for a deceleration (100 ms) and the 20 ms clear signal; the drives
; settle into INP within a few scans: 2 s is over ten times the longest standstill.
LDD<> D8340 D170
ORD<> D8350 D172
ORD<> D8360 D174
ORD<> D116 D176
OUT M482                ; progress this scan
LD M21
ANI M482
OUT T10 K20             ; homing watchdog, 2 s (contract.WATCHDOG_S)
LD T10
SET M42
LD M22
ANI M482
OUT T11 K20             ; move watchdog, 2 s
LD T11
SET M43
LDP M21                 ; a homing starts: no axis is homed yet (a client may have set them)
ZRST M310 M313
LD M17                  ; an accepted move or homing clears the lease refusal, as the other
LDP M21                 ; refusals
ORB
RST M45
LD M17                  ; accepted this scan: keep what the checks saw (restored at the top)
DMOV D100 D180
DMOV D102 D182
DMOV D104 D184
DMOV D106 D186
DMOV D200 D190
DMOV D202 D192
DMOV D204 D194
DMOV D206 D196
LD M8000
DMOV D8340 D170
DMOV D8350 D172
DMOV D8360 D174
DMOV D116 D176

; ---------- current values for the HMI ----------
LD M8000
DMOV D8340 D110         ; x
DMOV D8360 D112         ; y (Y002)
DMOV D8350 D114         ; z (Y001)
DFROM K0 K26 D116 K1    ; w (1PG current address)
MOV K4M30 D30           ; alarm code and summary again, as this scan left them (homing
LD<> D30 K0             ; clears some bits after the alarm rungs ran), so the status the
OUT M26                 ; HMI reads at END is consistent
LD M8000
DMOV K8M10 D20          ; status bits M10-M41 for the HMI's one-block poll
MOV D500 D40            ; boxes placed, inside the poll block

; ---------- guard (issue 13): the program's own state, kept for the next scan ----------
LD M20
OUT M460                ; the status bits M20-M23, M27 (restored from here at the top)
LD M21
OUT M461
LD M22
OUT M462
LD M23
OUT M463
LD M27
OUT M467
LD M8000
DMOV D8340 D160         ; the current values of Y000, Y001, Y002 and whether each output was
DMOV D8350 D162         ; in use: a value that changes while its output is idle was written
DMOV D8360 D164         ; from outside
LD M8340
OUT M470
LD M8350
OUT M471
LD M8360
OUT M472
FEND

; ======================================================================================
; Subroutines. Floats are FX3U singles in D pairs. Cell constants (cellspec/data/cell.toml):
; R = 700, R_x = 120, R_z = 250, R_xy = 400 mm; x_div = 500 pls/mm, y_div = 79577.47,
; z_div = 127323.95, w_div = 47746.48 pls/rad; P1 z = -250, Q1 z = -250 mm, clearance 150 mm;
; f_max = 100000 Hz, f_min = 10 Hz.
; ======================================================================================

; ---------- P20: the chosen point of the chosen box ----------
P20
LD M8000
SUB D630 K1 D700        ; k = n - 1 (eq. 1)
MUL D620 D621 D702      ; boxes per layer = rows x columns
DIV D700 D620 D704      ; D705 = k % rows = row
DIV D700 D702 D706      ; D706 = k / per layer = layer, D707 = k % per layer
DIV D707 D620 D708      ; D708 = column
MUL D702 D622 D816      ; boxes on the pallet (rows x columns x layers)
LD< D630 K1
OR> D630 D816
SET M41                 ; a box number outside the pattern: out of range (bit 11), no move
LD M8000
FLT D705 D710           ; row
FLT D708 D712           ; column
FLT D706 D714           ; layer
DMOV D600 D640          ; start P: pulses -> distance
DMOV D602 D642
DMOV D604 D644
CALL P10
DEMOV D654 D756         ; P's z_d (Q2 is at the start height)
DMOV D606 D640          ; pick P2
DMOV D608 D642
DMOV D610 D644
CALL P10
DEMOV D650 D750         ; P2's x_d, y_d (P1 is above P2)
DEMOV D652 D752
DMOV D612 D640          ; box #1's Q
DMOV D614 D642
DMOV D616 D644
CALL P10
DEMUL D712 D624 D716    ; eq. 1: x_n = x_1 - column * l_x
DESUB D650 D716 D720
DEMUL D710 D626 D716    ;        y_n = y_1 - row * l_y
DESUB D652 D716 D722
DEMUL D714 D628 D716    ;        z_n = z_1 + layer * l_z
DEADD D654 D716 D724
DEADD D724 E150 D726    ; Q1: max(-250, z_n + clearance)
DEMOV E-250 D728
DECMP D726 D728 M720
LD M720
DEMOV D726 D728
LD= D631 K1             ; P1 = (P2 x, P2 y, -250)
DEMOV D750 D660
DEMOV D752 D662
DEMOV E-250 D664
LD>= D631 K3            ; Q2, Q1, Q share x_n, y_n
DEMOV D720 D660
DEMOV D722 D662
LD= D631 K3             ; Q2 at the start height
DEMOV D756 D664
LD= D631 K4
DEMOV D728 D664
LD= D631 K5
DEMOV D724 D664
LD= D631 K1
OR>= D631 K3
CALL P11                ; eqs. 2-9: distance -> rounded pulses D670-D674
LD= D631 K0             ; P and P2 are taught: kept as taught (as the HMI's plan does)
DMOV D600 D670
DMOV D602 D672
DMOV D604 D674
LD= D631 K2
DMOV D606 D670
DMOV D608 D672
DMOV D610 D674
LD= D631 K5
AND= D630 K1            ; box #1's Q is the taught one
DMOV D612 D670
DMOV D614 D672
DMOV D616 D674
LD M8000
DFLT D672 D680          ; w = -(y_pls / y_div) * w_div, from the rounded y
DEDIV D680 E79577.47154594767 D680
DEMUL D680 E47746.482927568606 D680
DESUB K0 D680 D680
CALL P12
DMOV D682 D676
CALL P13                ; eqs. 17-18 from the current values
SRET

; ---------- P10: taught pulses D640/D642/D644 -> distance D650/D652/D654 (eqs. 10-16) ----------
P10
LD M8000
DFLT D644 D730
DEDIV D730 E127323.95447351628 D730   ; theta1 = z_pls / z_div (eq. 10)
DSIN D730 D732
DEMUL D732 E700 D732
DESUB D732 E250 D654    ; z_d = R sin theta1 - R_z (eq. 11)
DFLT D642 D734
DEDIV D734 E79577.47154594767 D734    ; theta2 = y_pls / y_div (eq. 12)
DFLT D640 D736
DEDIV D736 E500 D736    ; x_dis = x_pls / x_div
DCOS D730 D738
DEMUL D738 E700 D738
DEADD D736 E120 D740    ; rho = x_dis + R_x + R cos theta1 + R_xy
DEADD D740 D738 D740
DEADD D740 E400 D740
DCOS D734 D742
DEMUL D740 D742 D742
DESUB D742 E400 D650    ; x_d = rho cos theta2 - R_xy (eq. 16)
DEADD D650 E400 D744
DTAN D734 D746
DEMUL D746 D744 D652    ; y_d = tan theta2 (x_d + R_xy) (eq. 13)
SRET

; ---------- P11: distance D660/D662/D664 -> rounded pulses D670/D672/D674 (eqs. 2-9) ----------
P11
LD M8000
DEADD D664 E250 D730
DEDIV D730 E700 D730    ; sin theta1 = (z_d + R_z) / R (eqs. 3-4)
DASIN D730 D732         ; theta1 (an operation error outside -1..1: unreachable)
DEADD D660 E400 D734    ; u = x_d + R_xy
DCOS D732 D736
DEMUL D736 E700 D736
DESUB D660 E120 D738
DESUB D738 D736 D738    ; x_z = x_d - R_x - R cos theta1 (eq. 5)
DEMUL D734 D734 D740
DEMUL D662 D662 D742
DEADD D740 D742 D740
DSQR D740 D740
DESUB D740 D734 D740    ; x_y = sqrt(u^2 + y_d^2) - u (eq. 6)
DEDIV D662 D734 D742
DATAN D742 D744         ; theta2 = atan(y_d / u) (eq. 7)
DEADD D738 D740 D746    ; x_dis = x_z + x_y (eq. 8)
DEMUL D746 E500 D680    ; eq. 9
CALL P12
DMOV D682 D670
LD M8000
DEMUL D744 E79577.47154594767 D680
CALL P12
DMOV D682 D672
LD M8000
DEMUL D732 E127323.95447351628 D680
CALL P12
DMOV D682 D674
SRET

; ---------- P12: D680 -> D682, nearest whole pulse, halves away from zero ----------
P12
LD M8000
DECMP D680 K0 M700      ; M702: negative
LDI M702
DEADD D680 E0.5 D684
LD M702
DESUB D680 E0.5 D684
LD M8000
DINT D684 D682          ; INT discards the fraction
SRET

; ---------- P13: linked frequencies (eqs. 17-18) from the current values D110-D116 ----------
P13
LD M8000
DMOV D670 D100          ; targets of the register contract
DMOV D672 D102
DMOV D674 D104
DMOV D676 D106
DSUB D670 D110 D760     ; |delta| per axis
DSUB D672 D112 D762
DSUB D674 D114 D764
DSUB D676 D116 D766
LDD< D760 K0
DNEG D760
LDD< D762 K0
DNEG D762
LDD< D764 K0
DNEG D764
LDD< D766 K0
DNEG D766
LD M8000
DMOV D760 D778          ; lead = max |delta|
LDD> D762 D778
DMOV D762 D778
LDD> D764 D778
DMOV D764 D778
LDD> D766 D778
DMOV D766 D778
LD M8000
DFLT D778 D782
DEDIV D782 E100000 D780 ; t = lead / f_max (eq. 17)
DMOV D760 D790
CALL P14
DMOV D792 D200
LD M8000
DMOV D762 D790
CALL P14
DMOV D792 D202
LD M8000
DMOV D764 D790
CALL P14
DMOV D792 D204
LD M8000
DMOV D766 D790
CALL P14
DMOV D792 D206
SRET

; ---------- P14: |delta| D790, lead D778, t D780 -> whole Hz D792 (eq. 18) ----------
; 0 for an axis that does not move; else of floor/ceil of |delta| / t the one whose arrival
; time is nearer t (a tie: the higher), at least f_min, as hmi.linkage does.
P14
LD M8000
DMOV K0 D792
LDD= D790 K0
CJ P15
LD M8000
DFLT D790 D794
DEDIV D794 D782 D798
DEMUL D798 E100000 D798 ; exact = |delta| / lead * f_max
DMOV K10 D792
DECMP D798 E10 M730     ; M732: below f_min
LD M732
CJ P15
LD M8000
DINT D798 D800          ; floor
DMOV D800 D802
DINC D802               ; ceiling candidate
DFLT D800 D804
DFLT D802 D806
DEDIV D794 D804 D808
DESUB D808 D780 D808    ; late by (floor)
DEDIV D794 D806 D810
DESUB D780 D810 D810    ; early by (ceiling)
DMOV D802 D792
DECMP D808 D810 M733    ; M735: floor nearer
DECMP D804 D798 M736    ; M737: exact is whole
LD M735
OR M737
DMOV D800 D792
P15
SRET
END
